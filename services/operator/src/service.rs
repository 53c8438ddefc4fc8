//! The operator process: woken by each observation, it answers with the
//! surrogate's input for the same tick ([`OperatorStage`]).

use anyhow::{Context, Result};
use shared_types::{Observation, OperatorInput, Stage, services};
use teleop_runtime::ipc::{IpcContext, new_waitset};
use teleop_runtime::{Throttle, warn_throttled};

use crate::OperatorStage;

/// Runs `stage` until SIGINT/SIGTERM.
pub fn run(ctx: &IpcContext, mut stage: OperatorStage) -> Result<()> {
    let observations = ctx.inbox::<Observation>(services::OBSERVATION, 8)?;
    let inputs = ctx.outbox::<OperatorInput>(services::OPERATOR_INPUT)?;
    let waitset = new_waitset().context("creating the operator's WaitSet")?;
    let _guard = waitset
        .attach_notification(observations.listener())
        .context("attaching observations")?;
    let mut episode = None;
    let mut unusable_warning = Throttle::per_second();
    let mut spinner = ctx.spinner();
    loop {
        if !spinner.wait(&waitset, || observations.has_pending())? {
            break;
        }
        observations.drain_events();
        let mut pending = Vec::new();
        observations.for_each(|o| pending.push(*o))?;
        if !pending.is_empty() {
            spinner.paced();
        }
        for obs in pending {
            let mut input = stage.on_observation(&obs);
            if input.valid == 0 {
                warn_throttled!(
                    unusable_warning,
                    tick = obs.tick,
                    len = obs.len,
                    "observation unusable (size or NaN): no input"
                );
            } else if episode != Some(obs.episode) {
                episode = Some(obs.episode);
                tracing::info!(
                    tick = obs.tick,
                    episode = obs.episode,
                    "operator starts episode"
                );
            }
            input.stamps.mark_now(Stage::OperatorInput);
            inputs.send(&input)?;
        }
    }
    tracing::info!("operator stopped");
    Ok(())
}
