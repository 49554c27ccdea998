//! What work beside the control loop has cost: each job's run time and the control
//! thread's wait to join it (the two-rate filter's covariance lane, a long hose's take-off
//! estimate).

/// Jobs a record keeps (at least).
pub const LANE_RECORD: usize = 1024;

/// What jobs beside the loop have cost: the last [`LANE_RECORD`] of them (at least).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LaneRecord {
    /// Each job's run time on its thread, in order.
    pub jobs: Vec<std::time::Duration>,
    /// Each join's wait on the control thread (zero when the job was done), in order.
    pub waits: Vec<std::time::Duration>,
}

impl LaneRecord {
    /// Records a job's run time and the wait to join it (the last [`LANE_RECORD`] kept).
    pub fn push(&mut self, job: std::time::Duration, wait: std::time::Duration) {
        self.jobs.push(job);
        self.waits.push(wait);
        if self.jobs.len() > 2 * LANE_RECORD {
            self.jobs.drain(..LANE_RECORD);
            self.waits.drain(..LANE_RECORD);
        }
    }
}
