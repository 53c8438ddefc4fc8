//! A driver that replaces one that stopped: it goes on with the episode its
//! predecessor was running when the replay log allows, or says it cannot.

use std::path::Path;
use std::time::Instant;

use teleop_stage_kit::Resume;

use crate::replay_log::ReplayLog;
use crate::robot::Robot;
use crate::stage::DriverStage;

impl<R: Robot> DriverStage<R> {
    /// Opens the replay log at `replay_log` (if any), resumes the episode
    /// `resume` says was lost when the log holds it, and logs every period
    /// there from now on. Without a log, or when it cannot be used or does
    /// not hold the episode, the lost episode is announced aborted as the
    /// stage starts ([`teleop_stage_kit::Stage::on_start`]), so every stage
    /// drops it. Returns whether the lost episode goes on. A log that cannot
    /// be used is said and costs only the resume.
    pub fn take_over(&mut self, replay_log: Option<&Path>, resume: &Resume) -> bool {
        let resumed = self.open_replay_log(replay_log, resume.lost_episode);
        if let Some(lost) = resume.lost_episode
            && !resumed
        {
            self.start_event = Some(self.runner().aborted_event(lost, resume.next_tick));
            tracing::info!(episode = lost, "episode of the previous driver aborted");
        }
        resumed
    }

    fn open_replay_log(&mut self, path: Option<&Path>, lost: Option<u64>) -> bool {
        let Some(path) = path else {
            return false;
        };
        let action_dim = self.runner().robot().task().spec().action_dim;
        let (log, logged) = match ReplayLog::open(path, action_dim) {
            Ok(opened) => opened,
            Err(e) => {
                tracing::error!(error = %e, "replay log not usable: episodes cannot be resumed after a driver restart");
                return false;
            }
        };
        let mut resumed = false;
        if let (Some(lost), Some(logged)) = (lost, logged)
            && logged.episode == lost
        {
            let started = Instant::now();
            match self.resume_episode(&logged) {
                Ok(()) => {
                    resumed = true;
                    tracing::info!(
                        episode = lost,
                        periods = logged.periods.len(),
                        replay_ms = started.elapsed().as_secs_f64() * 1e3,
                        "episode of the previous driver resumed from the replay log"
                    );
                }
                Err(e) => tracing::warn!(episode = lost, error = %e, "episode not resumed"),
            }
        }
        self.attach_log(log);
        resumed
    }
}
