//! The driver as the graph drives it ([`Stage`]), in a process
//! (`teleop_processes::runner`) or in one (the in-process runner): a
//! command is checked and receipted, its period stepped once the receipt
//! is out, a tick observes, a run control asks for the episode's end. The
//! runner hands it the last tick's command before the next tick.

use shared_types::graph::{Message, Role};
use shared_types::{EpisodeEventKind, monotonic_ns};
use teleop_stage_kit::{Outgoing, Stage, warn_throttled};

use crate::{CommandCheck, DriverStage, Robot};

impl<R: Robot> Stage for DriverStage<R> {
    fn role(&self) -> Role {
        Role::Driver
    }

    fn on_start(&mut self, out: &mut Outgoing) {
        if let Some(event) = self.start_event.take() {
            out.send(event);
        }
    }

    fn on_message(&mut self, message: &Message, out: &mut Outgoing) {
        match message {
            Message::Tick(tick) => self.observe(tick.tick, tick.stamps, out),
            Message::Command(command) => {
                let (receipt, check) = self.on_command(command);
                match check {
                    CommandCheck::Accepted => {}
                    CommandCheck::Stale => warn_throttled!(
                        self.stale_warning,
                        tick = command.tick,
                        "stale command (not for the last observation) dropped"
                    ),
                    CommandCheck::Malformed => warn_throttled!(
                        self.malformed_warning,
                        tick = command.tick,
                        len = command.action().len(),
                        "malformed command rejected, holding"
                    ),
                }
                out.send(receipt);
            }
            Message::RunControl(control) => {
                if let Some(request) = self.on_run_control(control) {
                    tracing::info!(?request, "the episode ends at the next tick, on request");
                }
            }
            _ => {}
        }
    }

    fn on_sent(&mut self, out: &mut Outgoing) {
        // The coming period's physics now that the receipt is out (a
        // lockstep clock sends the next tick on it): the next tick
        // publishes its observation at once.
        self.advance();
        // The viewers' poses once the observation is out.
        if let Some((tick, episode)) = self.poses_due.take()
            && let Some(scene) = self.scene.as_mut()
            && let Some(poses) =
                scene.on_observed(self.runner.robot(), tick, episode, monotonic_ns())
        {
            out.send(*poses);
        }
    }

    fn on_stop(&mut self) {
        let c = self.counters();
        tracing::info!(
            rejected = c.rejected,
            held = c.held,
            stale = c.stale,
            not_ready = c.not_ready,
            "driver stopped"
        );
    }
}

impl<R: Robot> DriverStage<R> {
    /// Tick `tick`: the episode events, the scene's shapes of an episode
    /// that starts and the observation (carrying the tick's `stamps`); the
    /// poses for viewers follow in [`Stage::on_sent`].
    fn observe(&mut self, tick: u64, stamps: shared_types::StageStamps, out: &mut Outgoing) {
        let outcome = self.on_tick(tick);
        for event in outcome.events {
            out.send(event);
            tracing::info!(
                tick,
                episode = event.episode,
                kind = event.kind,
                steps = event.steps,
                "episode event"
            );
            if event.kind == EpisodeEventKind::Started as u32
                && let Some(scene) = self.scene.as_mut()
                && let Some(shapes) = scene.on_episode_started(self.runner.robot(), event.episode)
            {
                out.send(*shapes);
            }
        }
        let not_ready = self.counters().not_ready;
        if !self.runner().robot().ready() && not_ready % 100 == 1 {
            tracing::error!(
                tick,
                ticks = not_ready,
                "the robot is not ready (its controller has not acknowledged the episode's reset): no observation published"
            );
        }
        if let Some(mut obs) = outcome.observation {
            obs.stamps = stamps;
            if self.scene.is_some() {
                self.poses_due = Some((obs.tick, obs.episode));
            }
            out.send(obs);
        }
    }
}
