//! The API's requests as the control loop takes them: planning (validate, create, start)
//! handed to the blocking pool from the team as it is when asked, answers applied in the
//! order asked, and sent only once the tick's status is published, so that a client reading
//! after an answer reads what its command did. Also the mission store the status carries,
//! copied only when it moved.

use std::collections::VecDeque;
use std::sync::Arc;

use super::flight::{CommandError, FlightManager, MissionRecord};

/// A command from the API and where its answer goes.
#[derive(Debug)]
pub struct ApiRequest {
    /// The command.
    pub command: super::flight::TeamCommand,
    /// The answer.
    pub reply: tokio::sync::oneshot::Sender<Result<serde_json::Value, super::flight::CommandError>>,
    /// Set once the control task has handed it to planning (the API then tells a client
    /// that times out "busy, retry" rather than "not connected").
    pub planning: std::sync::Arc<std::sync::atomic::AtomicBool>,
}

/// What [`ApiRequest::new`] gives the asker: where the answer arrives.
pub type AnswerReceiver = tokio::sync::oneshot::Receiver<Result<serde_json::Value, super::flight::CommandError>>;

impl ApiRequest {
    /// A request for `command`, and where its answer will arrive.
    pub fn new(command: super::flight::TeamCommand) -> (Self, AnswerReceiver) {
        let (reply, answer) = tokio::sync::oneshot::channel();
        (Self { command, reply, planning: Default::default() }, answer)
    }
}

type Answer = Result<serde_json::Value, CommandError>;
type Reply = tokio::sync::oneshot::Sender<Answer>;
type PlanJob = tokio::task::JoinHandle<crate::mission::Planned>;

/// Requests taken, being planned, or answered and waiting for the status.
#[derive(Default)]
pub struct Requests {
    pending: VecDeque<(ApiRequest, Option<PlanJob>)>,
    answered: Vec<(Reply, Answer)>,
    /// The mission store as last published, and the version it was taken at.
    missions: Option<(u64, Arc<Vec<MissionRecord>>)>,
}

impl Requests {
    /// Takes what `rx` holds at ground time `t`, starting each one's planning if it needs any.
    pub fn take(&mut self, rx: &mut tokio::sync::mpsc::Receiver<ApiRequest>, fm: &FlightManager, t: f64) {
        while let Ok(req) = rx.try_recv() {
            let job = fm.planning(&req.command, t).map(|r| tokio::task::spawn_blocking(move || r.plan()));
            if job.is_some() {
                req.planning.store(true, std::sync::atomic::Ordering::Release);
            }
            self.pending.push_back((req, job));
        }
    }

    /// Runs, in the order asked, every request whose planning is done (or needs none).
    pub async fn apply(&mut self, fm: &mut FlightManager, t: f64) {
        while self.pending.front().is_some_and(|(_, job)| job.as_ref().is_none_or(|j| j.is_finished())) {
            let Some((req, job)) = self.pending.pop_front() else { break };
            let answer = match job {
                Some(j) => match j.await {
                    Ok(planned) => fm.command_planned(t, req.command, Some(planned)),
                    Err(e) => Err(CommandError::Conflict(format!("planning failed: {e}"))),
                },
                None => fm.command_planned(t, req.command, None),
            };
            self.answered.push((req.reply, answer));
        }
    }

    /// The mission store to publish: copied when it moved, and then only after a command or
    /// when `refresh` (the status rate: a running mission's progress moves every tick).
    pub fn missions(&mut self, fm: &FlightManager, refresh: bool) -> Arc<Vec<MissionRecord>> {
        let version = fm.missions_version();
        let copy_now = refresh || !self.answered.is_empty();
        match &self.missions {
            Some((v, m)) if *v == version || !copy_now => m.clone(),
            _ => {
                let m = Arc::new(fm.missions().to_vec());
                self.missions = Some((version, m.clone()));
                m
            }
        }
    }

    /// Sends the answers waiting (after the status is published, or when there is none).
    pub fn reply(&mut self) {
        for (reply, answer) in self.answered.drain(..) {
            let _ = reply.send(answer);
        }
    }
}
