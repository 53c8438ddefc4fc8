//! The assist process: woken by each assist request from ik-blend, it
//! answers with the stage's shared action for the same tick
//! ([`AssistStage::reply`]); a request past its deadline is dropped and
//! counted.

use anyhow::{Context, Result};
use shared_types::graph::Role;
use shared_types::{AssistReply, AssistRequest, monotonic_ns};
use teleop_assist::AssistStage;
use teleop_runtime::ipc::{IpcContext, new_waitset};
use teleop_runtime::{Throttle, warn_throttled};

/// Answers assist requests with `stage` until SIGINT/SIGTERM.
pub fn serve(ctx: &IpcContext, mut stage: AssistStage) -> Result<()> {
    let requests = ctx.subscribe::<AssistRequest>(Role::Assist)?;
    let replies = ctx.publish::<AssistReply>(Role::Assist)?;
    let waitset = new_waitset().context("creating the assist's WaitSet")?;
    let _guard = waitset
        .attach_notification(requests.listener())
        .context("attaching assist requests")?;
    let mut pending: Vec<AssistRequest> = Vec::with_capacity(8);
    let mut expired_warning = Throttle::per_second();
    let mut spinner = ctx.spinner();
    loop {
        if !spinner.wait(&waitset, || requests.has_pending())? {
            break;
        }
        requests.drain_events();
        pending.clear();
        requests.for_each(|r| pending.push(*r))?;
        if !pending.is_empty() {
            spinner.paced();
        }
        for request in &pending {
            match stage.reply(request, monotonic_ns()) {
                Some(reply) => replies.send(&reply)?,
                None => warn_throttled!(
                    expired_warning,
                    tick = request.tick,
                    expired = stage.counters().expired,
                    "assist request past its deadline: dropped"
                ),
            }
        }
    }
    let c = stage.counters();
    tracing::info!(
        answered = c.answered,
        rejected = c.rejected,
        expired = c.expired,
        "assist stopped"
    );
    Ok(())
}
