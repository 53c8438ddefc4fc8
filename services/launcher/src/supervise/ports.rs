//! The launcher's ports during a run: what it folds into the monitor,
//! what steers it, what it publishes.

use anyhow::Result;
use shared_types::graph::Role;
use shared_types::{
    CommandReceipt, DriverSwap, EpisodeEvent, GroupStatus, HostReady, RecorderStatus, Tick,
};
use teleop_runtime::ipc as rt_ipc;
use teleop_runtime::ipc::IpcContext;

use crate::group::{Group, RecoverySignal};
use crate::monitor::Monitor;

/// The launcher's subscriptions to the loop's progress.
pub(super) struct Inboxes {
    pub(super) ticks: rt_ipc::Inbox<Tick>,
    pub(super) receipts: rt_ipc::Inbox<CommandReceipt>,
    pub(super) episodes: rt_ipc::Inbox<EpisodeEvent>,
    pub(super) recorder_status: rt_ipc::Inbox<RecorderStatus>,
}

impl Inboxes {
    /// Folds everything that arrived into the monitor (and the group's
    /// recovery and swap bookkeeping).
    pub(super) fn read(&self, monitor: &mut Monitor, group: &mut Group) -> Result<()> {
        self.ticks.for_each(|t| monitor.on_tick(t))?;
        self.receipts.for_each(|r| {
            monitor.on_receipt(r);
            if let Some(at) = r.stamps.get(shared_types::Stage::CommandReceived) {
                let shared = r.source == shared_types::CommandSource::Shared as u32;
                group.on_command(at, shared, monitor);
            }
        })?;
        self.episodes.for_each(|e| monitor.on_episode(e))?;
        if let Some(s) = self.recorder_status.latest()? {
            monitor.on_recorder_status(&s);
            group.on_signal(RecoverySignal::RecorderStatus, shared_types::monotonic_ns());
        }
        Ok(())
    }
}

/// Every port the launcher has: what it folds, what steers it, what it
/// publishes. They live apart from [`Supervisor`] because the WaitSet's
/// attachments borrow them for the whole run.
pub(super) struct Ports {
    pub(super) inboxes: Inboxes,
    pub(super) controls: rt_ipc::Inbox<shared_types::ControlUpdate>,
    pub(super) run_controls: rt_ipc::Inbox<shared_types::RunControl>,
    pub(super) swap_requests: rt_ipc::Inbox<DriverSwap>,
    pub(super) group_status: rt_ipc::Outbox<GroupStatus>,
    pub(super) host_ready: rt_ipc::Outbox<HostReady>,
}

impl Ports {
    /// Opens every port of the launcher's role, as the graph declares them.
    pub(super) fn open(ctx: &IpcContext) -> Result<Self> {
        let me = Role::Launcher;
        Ok(Self {
            inboxes: Inboxes {
                ticks: ctx.subscribe::<Tick>(me)?,
                receipts: ctx.subscribe::<CommandReceipt>(me)?,
                episodes: ctx.subscribe::<EpisodeEvent>(me)?,
                recorder_status: ctx.subscribe::<RecorderStatus>(me)?,
            },
            controls: ctx.subscribe::<shared_types::ControlUpdate>(me)?,
            run_controls: ctx.subscribe::<shared_types::RunControl>(me)?,
            swap_requests: ctx.subscribe::<DriverSwap>(me)?,
            group_status: ctx.publish::<GroupStatus>(me)?,
            host_ready: ctx.publish::<HostReady>(me)?,
        })
    }
}
