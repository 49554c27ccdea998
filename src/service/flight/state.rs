//! The team's state as one value: each variant carries the data only it has (the take-off's
//! height, the mission being flown, when a hold for a lost link turns into a landing), so
//! that no combination the flight manager cannot be in can be written down.

use super::TeamMode;
use crate::mission::Plan;

/// The mission being flown.
#[derive(Debug, Clone)]
pub(super) struct Active {
    pub id: u32,
    pub plan: Plan,
    /// Ground time of τ = 0 (None until every vehicle is in OFFBOARD).
    pub origin: Option<f64>,
    /// τ at which it was paused.
    pub paused: Option<f64>,
}

/// A take-off under way.
#[derive(Debug, Clone, Copy)]
pub(super) struct Takeoff {
    /// Target height of the vehicles (model frame) \[m\].
    pub z: f64,
    /// Since when every vehicle has been at the height.
    pub reached_since: Option<f64>,
    /// Whether the filter runs (from when the height is first reached).
    pub estimating: bool,
    /// A take-over of vehicles already flying on their own hold (an air start): nothing is
    /// armed or climbed, the height counts as reached once every vehicle is heard.
    pub in_air: bool,
}

impl Takeoff {
    /// A take-off to the vehicles' height `z` (model frame).
    pub fn to(z: f64) -> Self {
        Self { z, reached_since: None, estimating: false, in_air: false }
    }

    /// A take-over in the air: the vehicles hold on their own where they are while the
    /// estimate settles.
    pub fn in_air() -> Self {
        Self { z: f64::NAN, reached_since: None, estimating: false, in_air: true }
    }
}

/// The team on the LQR.
#[derive(Debug, Clone, Default)]
pub(super) struct Flight {
    /// The mission flown, if any (None: a held formation).
    pub mission: Option<Active>,
    /// Whether every vehicle was in OFFBOARD at the last flying tick.
    pub all_offboard: bool,
    /// Whether the estimate was trusted at the last check (a filter reset then is a
    /// divergence); trust is earned again at every engagement.
    pub estimate_settled: bool,
}

/// The team's state.
#[derive(Debug, Clone)]
pub(super) enum TeamState {
    /// Not commanding.
    Idle,
    /// Arming and climbing to a height; a mission that began with a take-off rides along.
    TakingOff(Takeoff, Option<Active>),
    /// On the LQR.
    Flying(Flight),
    /// Every vehicle on its own hold; `lands_at`: a vehicle's link was lost, and the team
    /// lands at that ground time if a link is still lost then.
    Holding { lands_at: Option<f64> },
    /// Every vehicle landing on its own; the mission whose last step this landing is, if one.
    Landing(Option<Active>),
    /// Every vehicle force-disarmed.
    Estopped,
}

impl TeamState {
    /// The mode it is, as the status and the journal name it.
    pub fn mode(&self) -> TeamMode {
        match self {
            Self::Idle => TeamMode::Idle,
            Self::TakingOff(..) => TeamMode::TakingOff,
            Self::Flying(_) => TeamMode::Flying,
            Self::Holding { .. } => TeamMode::Holding,
            Self::Landing(_) => TeamMode::Landing,
            Self::Estopped => TeamMode::Estopped,
        }
    }

    /// The mission flown, if any.
    pub fn mission(&self) -> Option<&Active> {
        match self {
            Self::TakingOff(_, m) | Self::Landing(m) | Self::Flying(Flight { mission: m, .. }) => m.as_ref(),
            _ => None,
        }
    }

    /// The mission flown, to change.
    pub fn mission_mut(&mut self) -> Option<&mut Active> {
        match self {
            Self::TakingOff(_, m) | Self::Landing(m) | Self::Flying(Flight { mission: m, .. }) => m.as_mut(),
            _ => None,
        }
    }

    /// Takes the mission flown out of the state (it ended).
    pub fn take_mission(&mut self) -> Option<Active> {
        match self {
            Self::TakingOff(_, m) | Self::Landing(m) | Self::Flying(Flight { mission: m, .. }) => m.take(),
            _ => None,
        }
    }

    /// Puts `a` in as the mission flown; refused, with the mode, where no mission can be
    /// flown (idle, holding, emergency-stopped).
    pub fn fly_mission(&mut self, a: Active) -> Result<(), TeamMode> {
        match self {
            Self::TakingOff(_, m) | Self::Landing(m) | Self::Flying(Flight { mission: m, .. }) => {
                *m = Some(a);
                Ok(())
            }
            _ => Err(self.mode()),
        }
    }

    /// Whether the estimate is advanced (on the LQR, or a take-off's hose hanging free).
    pub fn estimating(&self) -> bool {
        match self {
            Self::Flying(_) => true,
            Self::TakingOff(to, _) => to.estimating,
            _ => false,
        }
    }

    /// Whether the team is off the ground or on its way up (a disarm then is a failsafe).
    pub fn airborne(&self) -> bool {
        matches!(self, Self::Flying(_) | Self::Holding { .. } | Self::TakingOff(..))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn active(id: u32) -> Active {
        use crate::mission::{Mission, Step, compile};
        use nalgebra::Vector3;
        let (p, _, _) = crate::bench::two_quad_system(3, 1.0, 0.1);
        let eq = crate::flatness::Equilibrium::from_positions(&p, &[Vector3::zeros(), Vector3::x() * 0.6], &[0.0; 2])
            .unwrap();
        let m = Mission { name: None, steps: vec![Step::Hold { formation: None, duration: 1.0 }] };
        Active { id, plan: compile(&p, &eq, Vector3::zeros(), &m).unwrap(), origin: None, paused: None }
    }

    #[test]
    fn only_a_take_off_a_flight_or_a_landing_carries_a_mission() {
        let idle = [TeamState::Idle, TeamState::Holding { lands_at: Some(3.0) }, TeamState::Estopped];
        for mut s in idle {
            let mode = s.mode();
            assert_eq!(s.fly_mission(active(7)), Err(mode), "{mode:?} takes no mission");
            assert!(s.mission().is_none() && s.take_mission().is_none());
        }
        let carrying = [
            TeamState::TakingOff(Takeoff::to(1.0), None),
            TeamState::Flying(Flight::default()),
            TeamState::Landing(None),
        ];
        for mut s in carrying {
            let mode = s.mode();
            assert!(s.fly_mission(active(3)).is_ok(), "{mode:?} carries a mission");
            assert_eq!(s.mission().map(|a| a.id), Some(3));
            s.mission_mut().unwrap().paused = Some(1.0);
            assert_eq!(s.take_mission().and_then(|a| a.paused), Some(1.0));
            assert!(s.mission().is_none(), "taken out");
            assert_eq!(s.mode(), mode, "the state stays what it was");
        }
    }

    #[test]
    fn the_estimate_advances_in_flight_and_once_a_take_off_estimates() {
        let mut to = Takeoff::to(1.0);
        assert!(!TeamState::TakingOff(to, None).estimating());
        to.estimating = true;
        assert!(TeamState::TakingOff(to, None).estimating());
        assert!(TeamState::Flying(Flight::default()).estimating());
        assert!(!TeamState::Holding { lands_at: None }.estimating() && !TeamState::Idle.estimating());
        assert!(TeamState::Holding { lands_at: None }.airborne() && !TeamState::Landing(None).airborne());
    }
}
