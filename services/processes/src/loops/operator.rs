//! The operator process: woken by each observation, it answers with the
//! surrogate's input for the same tick ([`OperatorStage`]).

use anyhow::{Context, Result};
use shared_types::graph::Role;
use shared_types::{Observation, OperatorInput, Stage};
use teleop_runtime::Inbox;
use teleop_runtime::ipc::{IpcContext, ServiceWaitSet, Spinner, new_waitset};
use teleop_runtime::{Throttle, warn_throttled};

use teleop_operator::OperatorStage;

/// Waits for the next observations (their event wakes the operator), and
/// marks the tick's pace when some came; `None` once the process is to
/// stop. The surrogate's loop and the device bridge's share it.
pub(super) fn next_observations(
    spinner: &mut Spinner,
    waitset: &ServiceWaitSet,
    observations: &Inbox<Observation>,
) -> Result<Option<Vec<Observation>>> {
    if !spinner.wait(waitset, || observations.has_pending())? {
        return Ok(None);
    }
    observations.drain_events();
    let mut pending = Vec::new();
    observations.for_each(|o| pending.push(*o))?;
    if !pending.is_empty() {
        spinner.paced();
    }
    Ok(Some(pending))
}

/// Runs `stage` until SIGINT/SIGTERM.
pub fn run(ctx: &IpcContext, mut stage: OperatorStage) -> Result<()> {
    let observations = ctx.subscribe::<Observation>(Role::Operator)?;
    let inputs = ctx.publish::<OperatorInput>(Role::Operator)?;
    let waitset = new_waitset().context("creating the operator's WaitSet")?;
    let _guard = waitset
        .attach_notification(observations.listener())
        .context("attaching observations")?;
    let mut episode = None;
    let mut unusable_warning = Throttle::per_second();
    let mut spinner = ctx.spinner();
    loop {
        let Some(pending) = next_observations(&mut spinner, &waitset, &observations)? else {
            break;
        };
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
