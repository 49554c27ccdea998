//! Which telemetry a vehicle streams, how often, and the one-shot messages asked for: PX4's
//! onboard-link defaults, changed by SET_MESSAGE_INTERVAL and REQUEST_MESSAGE. Pure: time is
//! an argument.

use mavlink::dialects::common::MavResult;

/// One telemetry stream of the emulated vehicles.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    /// HEARTBEAT.
    Heartbeat,
    /// ATTITUDE_QUATERNION.
    Attitude,
    /// LOCAL_POSITION_NED.
    LocalPosition,
    /// HIGHRES_IMU.
    Imu,
    /// SYS_STATUS.
    SysStatus,
    /// BATTERY_STATUS.
    Battery,
    /// GLOBAL_POSITION_INT.
    GlobalPosition,
    /// ATTITUDE_TARGET.
    AttitudeTarget,
    /// ODOMETRY.
    Odometry,
    /// ATTITUDE (Euler angles).
    AttitudeEuler,
}

impl Stream {
    /// Every stream, in the order they are sent within one instant.
    pub const ALL: [Stream; 10] = [
        Stream::Heartbeat,
        Stream::Attitude,
        Stream::LocalPosition,
        Stream::Imu,
        Stream::SysStatus,
        Stream::Battery,
        Stream::GlobalPosition,
        Stream::AttitudeTarget,
        Stream::Odometry,
        Stream::AttitudeEuler,
    ];

    /// The MAVLink message id.
    pub fn message_id(self) -> u32 {
        match self {
            Stream::Heartbeat => 0,
            Stream::Attitude => 31,
            Stream::LocalPosition => 32,
            Stream::Imu => 105,
            Stream::SysStatus => 1,
            Stream::Battery => 147,
            Stream::GlobalPosition => 33,
            Stream::AttitudeTarget => 83,
            Stream::Odometry => 331,
            Stream::AttitudeEuler => 30,
        }
    }

    /// PX4's default rate on the onboard link \[Hz\].
    pub fn default_rate(self) -> f64 {
        match self {
            Stream::Heartbeat | Stream::SysStatus | Stream::Battery => 1.0,
            Stream::Attitude | Stream::LocalPosition | Stream::Imu | Stream::AttitudeTarget => 50.0,
            Stream::GlobalPosition => 10.0,
            Stream::Odometry => 30.0,
            // PX4 streams it faster; a ground station's display needs no more.
            Stream::AttitudeEuler => 10.0,
        }
    }

    fn of(message_id: f32) -> Option<Stream> {
        Stream::ALL.into_iter().find(|s| s.message_id() as f32 == message_id)
    }
}

/// The schedule of one vehicle's streams.
#[derive(Debug, Clone)]
pub struct Schedule {
    /// Per stream: interval \[s\] (None: disabled) and next send time.
    slots: [(Option<f64>, f64); 10],
    /// Messages asked for once, sent at the next instant.
    requested: Vec<Stream>,
}

impl Default for Schedule {
    fn default() -> Self {
        Self { slots: Stream::ALL.map(|s| (Some(1.0 / s.default_rate()), 0.0)), requested: Vec::new() }
    }
}

/// The longest interval SET_MESSAGE_INTERVAL accepts \[s\] (a stream slower than this is
/// as good as off; refuse rather than schedule it an hour away).
const MAX_INTERVAL: f64 = 60.0;
/// The fastest rate accepted \[Hz\] (the plant runs at 1 kHz).
const MAX_RATE: f64 = 500.0;

impl Schedule {
    /// The streams due at `t` (each then rescheduled), then the one-shot requests.
    pub fn due(&mut self, t: f64) -> Vec<Stream> {
        let mut out = Vec::new();
        for (k, (interval, next)) in self.slots.iter_mut().enumerate() {
            let Some(dt) = *interval else { continue };
            if t + 1e-9 >= *next {
                // Keep the phase; after a stall, restart from now rather than burst.
                *next += dt;
                if *next <= t {
                    *next = t + dt;
                }
                out.push(Stream::ALL[k]);
            }
        }
        out.append(&mut self.requested);
        out
    }

    /// MAV_CMD_SET_MESSAGE_INTERVAL: `message_id`, `interval_us` (−1 disables, 0 restores
    /// the default, otherwise the interval in µs). Unknown messages are UNSUPPORTED; an
    /// interval out of range is DENIED.
    pub fn set_interval(&mut self, message_id: f32, interval_us: f32, t: f64) -> MavResult {
        let Some(s) = Stream::of(message_id) else { return MavResult::MAV_RESULT_UNSUPPORTED };
        let k = Stream::ALL.iter().position(|x| *x == s).expect("listed");
        let interval = if interval_us == -1.0 {
            None
        } else if interval_us == 0.0 {
            Some(1.0 / s.default_rate())
        } else if interval_us.is_finite() && (1e6 / MAX_RATE..=MAX_INTERVAL * 1e6).contains(&f64::from(interval_us)) {
            Some(f64::from(interval_us) * 1e-6)
        } else {
            return MavResult::MAV_RESULT_DENIED;
        };
        self.slots[k] = (interval, t);
        MavResult::MAV_RESULT_ACCEPTED
    }

    /// MAV_CMD_REQUEST_MESSAGE: `message_id` once, at the next instant.
    pub fn request(&mut self, message_id: f32) -> MavResult {
        match Stream::of(message_id) {
            Some(s) => {
                self.requested.push(s);
                MavResult::MAV_RESULT_ACCEPTED
            }
            None => MavResult::MAV_RESULT_UNSUPPORTED,
        }
    }

    /// The interval of `stream` \[s\] (None: disabled).
    pub fn interval(&self, stream: Stream) -> Option<f64> {
        self.slots[Stream::ALL.iter().position(|x| *x == stream).expect("listed")].0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// How many times `stream` is sent in [from, from + 1 s) at a 1 ms plant step.
    fn count(s: &mut Schedule, stream: Stream, from: f64) -> usize {
        (0..1000).map(|k| s.due(from + k as f64 * 1e-3).iter().filter(|x| **x == stream).count()).sum()
    }

    #[test]
    fn defaults_intervals_and_requests() {
        let mut s = Schedule::default();
        assert_eq!(count(&mut s, Stream::Odometry, 0.0), 30);
        assert_eq!(s.set_interval(331.0, 10_000.0, 1.0), MavResult::MAV_RESULT_ACCEPTED);
        assert_eq!(count(&mut s, Stream::Odometry, 1.0), 100, "100 Hz now");
        assert_eq!(s.set_interval(331.0, -1.0, 2.0), MavResult::MAV_RESULT_ACCEPTED);
        assert_eq!(s.interval(Stream::Odometry), None);
        assert_eq!(s.set_interval(331.0, 0.0, 2.0), MavResult::MAV_RESULT_ACCEPTED);
        assert_eq!(s.interval(Stream::Odometry), Some(1.0 / 30.0));
        assert_eq!(s.set_interval(9999.0, 1e4, 2.0), MavResult::MAV_RESULT_UNSUPPORTED);
        assert_eq!(s.set_interval(31.0, 10.0, 2.0), MavResult::MAV_RESULT_DENIED, "10 us: too fast");
        assert_eq!(s.set_interval(31.0, f32::NAN, 2.0), MavResult::MAV_RESULT_DENIED);
        assert_eq!(s.request(147.0), MavResult::MAV_RESULT_ACCEPTED);
        assert!(s.due(2.0005).contains(&Stream::Battery));
        assert_eq!(s.request(12345.0), MavResult::MAV_RESULT_UNSUPPORTED);
    }
}
