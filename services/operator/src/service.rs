//! The operator process: woken by each observation, it answers with the
//! surrogate's input for the same tick.

use anyhow::{Context, Result};
use shared_types::{Observation, OperatorInput, Stage, services};
use teleop_runtime::ipc::{IpcContext, new_waitset, wait_for_events};
use teleop_runtime::profile::Profile;

use crate::{OperatorParams, SceneView, SurrogateOperator, operator_seed};

/// Runs the surrogate operator until SIGINT/SIGTERM.
pub fn run(profile: &Profile, ctx: &IpcContext) -> Result<()> {
    let params = OperatorParams::for_skill(profile.operator.profile);
    let mut operator = SurrogateOperator::new(params, profile.tick_period_s());
    let observations = ctx.inbox::<Observation>(services::OBSERVATION, 8)?;
    let inputs = ctx.outbox::<OperatorInput>(services::OPERATOR_INPUT)?;
    let waitset = new_waitset().context("creating the operator's WaitSet")?;
    let _guard = waitset
        .attach_notification(observations.listener())
        .context("attaching observations")?;
    let mut episode = None;
    loop {
        if !wait_for_events(&waitset, None)? {
            break;
        }
        observations.drain_events();
        let mut pending = Vec::new();
        observations.for_each(|o| pending.push(*o))?;
        for obs in pending {
            let Some(view) = SceneView::from_observation(&obs) else {
                tracing::warn!(
                    tick = obs.tick,
                    len = obs.len,
                    "observation unusable (size or NaN): no input"
                );
                let input = OperatorInput {
                    tick: obs.tick,
                    episode: obs.episode,
                    stamps: obs.stamps,
                    ..Default::default()
                };
                inputs.send(&input)?;
                continue;
            };
            if episode != Some(obs.episode) || obs.episode_step == 0 {
                operator.reset(operator_seed(obs.episode_seed), &view);
                episode = Some(obs.episode);
                tracing::info!(
                    tick = obs.tick,
                    episode = obs.episode,
                    "operator starts episode"
                );
            }
            let mut input = operator.act(&view);
            input.tick = obs.tick;
            input.episode = obs.episode;
            input.stamps = obs.stamps;
            input.stamps.mark_now(Stage::OperatorInput);
            inputs.send(&input)?;
        }
    }
    tracing::info!("operator stopped");
    Ok(())
}
