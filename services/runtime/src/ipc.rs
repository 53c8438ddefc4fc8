//! iceoryx2 plumbing: one node per process, isolated by a per-run prefix,
//! and typed ports that pair a publish-subscribe service with an event
//! service so receivers block on a WaitSet.
//!
//! Ports are opened by message type and role: the graph
//! ([`shared_types::graph`]) binds each message type to its service
//! ([`Topic`]) and says who may publish and subscribe and with what depth,
//! so a port cannot be opened by a name or with a depth of its own.
//!
//! ```no_run
//! use teleop_runtime::ipc::IpcContext;
//! use shared_types::Tick;
//! use shared_types::graph::Role;
//!
//! let ctx = IpcContext::new("example", "tlp_doc_")?;
//! let tx = ctx.publish::<Tick>(Role::Clock)?;
//! let rx = ctx.subscribe::<Tick>(Role::Driver)?;
//! tx.send(&Tick::default())?;
//! rx.drain_events();
//! assert!(rx.latest()?.is_some());
//! # Ok::<(), teleop_runtime::IpcError>(())
//! ```

use core::fmt::Debug;
use core::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use core::time::Duration;
use std::time::Instant;

use iceoryx2::node::{NodeState, NodeWaitFailure};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections as _;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::PortFactory as _;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;
use iceoryx2::waitset::WaitSetRunResult;
use iceoryx2_bb_posix::signal::SignalHandler;
use shared_types::graph::{Role, ServiceId, ServiceSpec, Topic, TopicVisitor};
use shared_types::services;

/// Environment variable that names the run's iceoryx2 prefix.
pub const PREFIX_ENV: &str = "TELEOP_IOX_PREFIX";
/// Prefix used when [`PREFIX_ENV`] is not set.
pub const DEFAULT_PREFIX: &str = "teleop_";

pub mod any_port;
pub mod config_file;
pub mod error;
pub mod hop;
pub mod link_keys;

pub use any_port::{AnyInbox, AnyOutbox};
pub use config_file::{CONFIG_FILE, ConfigFileError, run_config_toml, write_run_config};
pub use error::{
    CleanupError, ConfigError, GraphError, InboxError, IpcError, NodeError, NodeListError,
    OutboxError, ReceiveError, SendError, ServiceError, WaitSetError,
};
pub use hop::{HopEcho, HopError, HopProbe};
/// Limits of every service (declared with the graph).
pub use shared_types::graph::{MAX_BUFFER, MAX_NODES, MAX_PUBLISHERS, MAX_SUBSCRIBERS};

/// The longest prefix whose event sockets fit a Unix socket path (108
/// bytes): the prefix is in the root directory and in each file's name, so
/// a 29-byte prefix already fails when a listener is created.
pub const MAX_PREFIX_LEN: usize = 28;

/// The iceoryx2 configuration of a run: a private prefix and root path, so
/// parallel runs (tests) never see each other's services.
pub fn run_config(prefix: &str) -> Result<Config, ConfigError> {
    if prefix.len() > MAX_PREFIX_LEN {
        return Err(ConfigError::PrefixTooLong {
            prefix: prefix.to_owned(),
            len: prefix.len(),
            max: MAX_PREFIX_LEN,
        });
    }
    let mut config = Config::default();
    config.global.prefix =
        FileName::new(prefix.as_bytes()).map_err(|source| ConfigError::InvalidPrefix {
            prefix: prefix.to_owned(),
            source,
        })?;
    let root = format!("/tmp/iceoryx2/{prefix}/");
    let root_path = Path::new(root.as_bytes())
        .map_err(|source| ConfigError::InvalidRootPath { path: root, source })?;
    config.global.set_root_path(&root_path);
    // The graph's limits as the defaults: a service some other program
    // creates first (the link tunnel's mirror of one the other host offers,
    // the iox2 tool) then admits every stage that opens it with them.
    let pubsub = &mut config.defaults.publish_subscribe;
    pubsub.max_publishers = MAX_PUBLISHERS;
    pubsub.max_subscribers = MAX_SUBSCRIBERS;
    pubsub.subscriber_max_buffer_size = MAX_BUFFER;
    pubsub.publisher_history_size = shared_types::graph::RECORDER_HISTORY;
    pubsub.max_nodes = MAX_NODES;
    let event = &mut config.defaults.event;
    event.max_notifiers = EVENT_MAX_NOTIFIERS;
    event.max_listeners = MAX_SUBSCRIBERS;
    event.max_nodes = MAX_NODES;
    Ok(config)
}

/// Notifiers an event service admits: the data service's publishers, a
/// link tunnel's and a spare.
const EVENT_MAX_NOTIFIERS: usize = MAX_PUBLISHERS + 2;

/// The process's iceoryx2 node and configuration.
#[derive(Debug)]
pub struct IpcContext {
    node: Node<ipc::Service>,
    config: Config,
    spin: Duration,
    period: Duration,
}

impl IpcContext {
    /// Creates the node `name` under `prefix`. From here on SIGINT and
    /// SIGTERM are captured ([`capture_stop_requests`]), so a process
    /// asked to stop while it is still opening its ports finishes opening
    /// them and stops at its first wait, removing what it created.
    pub fn new(name: &str, prefix: &str) -> Result<Self, NodeError> {
        capture_stop_requests();
        let config = run_config(prefix)?;
        let node_name = NodeName::new(name).map_err(|source| NodeError::InvalidName {
            name: name.to_owned(),
            source,
        })?;
        let node = NodeBuilder::new()
            .name(&node_name)
            .config(&config)
            .create::<ipc::Service>()
            .map_err(|source| NodeError::Create {
                name: name.to_owned(),
                source,
            })?;
        Ok(Self {
            node,
            config,
            spin: Duration::ZERO,
            period: Duration::ZERO,
        })
    }

    /// Sets how long a loop polls for its next message before it blocks
    /// ([`wait_spinning`], [`Spinner`]) in a run that ticks every
    /// `period`; a zero spin (the default) blocks at once.
    pub fn set_spin(&mut self, spin: Duration, period: Duration) {
        self.spin = spin;
        self.period = period;
    }

    /// How long a loop polls before it blocks.
    pub fn spin(&self) -> Duration {
        self.spin
    }

    /// A [`Spinner`] for a loop that gets one paced message per tick.
    pub fn spinner(&self) -> Spinner {
        Spinner {
            period: self.period,
            spin: self.spin,
            anchor: None,
        }
    }

    /// Creates the node `name` under the prefix from [`PREFIX_ENV`].
    pub fn from_env(name: &str) -> Result<Self, NodeError> {
        let prefix = std::env::var(PREFIX_ENV).unwrap_or_else(|_| DEFAULT_PREFIX.to_owned());
        Self::new(name, &prefix)
    }

    /// The node.
    pub fn node(&self) -> &Node<ipc::Service> {
        &self.node
    }

    /// The run's iceoryx2 configuration.
    pub fn config(&self) -> &Config {
        &self.config
    }

    fn pubsub<T: Debug + ZeroCopySend>(
        &self,
        name: &str,
    ) -> Result<PortFactory<ipc::Service, T, ()>, ServiceError> {
        let service_name = ServiceName::new(name).map_err(|source| ServiceError::InvalidName {
            name: name.to_owned(),
            source,
        })?;
        self.node
            .service_builder(&service_name)
            .publish_subscribe::<T>()
            .max_publishers(MAX_PUBLISHERS)
            .max_subscribers(MAX_SUBSCRIBERS)
            .subscriber_max_buffer_size(MAX_BUFFER)
            // Every opener must ask for the same history: the graph's.
            .history_size(ServiceSpec::named(name).map_or(0, ServiceSpec::history_size))
            .max_nodes(MAX_NODES)
            .open_or_create()
            .map_err(|source| ServiceError::PublishSubscribe {
                name: name.to_owned(),
                source,
            })
    }

    fn event(
        &self,
        name: &str,
    ) -> Result<iceoryx2::service::port_factory::event::PortFactory<ipc::Service>, ServiceError>
    {
        let event_name = services::event_of(name);
        let service_name =
            ServiceName::new(&event_name).map_err(|source| ServiceError::InvalidName {
                name: event_name.clone(),
                source,
            })?;
        self.node
            .service_builder(&service_name)
            .event()
            .max_notifiers(EVENT_MAX_NOTIFIERS)
            .max_listeners(MAX_SUBSCRIBERS)
            .max_nodes(MAX_NODES)
            .open_or_create()
            .map_err(|source| ServiceError::Event {
                name: event_name,
                source,
            })
    }

    /// Publishers and subscribers connected to data service `name` of `T`
    /// right now (opens the service without adding a port).
    pub(crate) fn port_counts<T: Debug + ZeroCopySend>(
        &self,
        name: &str,
    ) -> Result<PortCounts, ServiceError> {
        let service = self.pubsub::<T>(name)?;
        let dynamic = service.dynamic_config();
        Ok(PortCounts {
            publishers: dynamic.number_of_publishers(),
            subscribers: dynamic.number_of_subscribers(),
        })
    }

    /// A sender on data service `name` (the graph's ports go through
    /// [`Self::publish`]; the name is for the runtime's own probes).
    pub(crate) fn outbox<T: Debug + ZeroCopySend>(
        &self,
        name: &str,
    ) -> Result<Outbox<T>, OutboxError> {
        let service = self.pubsub::<T>(name)?;
        let publisher =
            service
                .publisher_builder()
                .create()
                .map_err(|source| OutboxError::Publisher {
                    name: name.to_owned(),
                    source,
                })?;
        let notifier = self
            .event(name)?
            .notifier_builder()
            .create()
            .map_err(|source| OutboxError::Notifier {
                name: name.to_owned(),
                source,
            })?;
        Ok(Outbox {
            name: name.to_owned(),
            service,
            publisher,
            notifier,
        })
    }

    /// A receiver on data service `name` that buffers up to `buffer`
    /// samples (the graph's ports go through [`Self::subscribe`]).
    pub(crate) fn inbox<T: Debug + ZeroCopySend>(
        &self,
        name: &str,
        buffer: usize,
    ) -> Result<Inbox<T>, InboxError> {
        self.inbox_with_history(name, buffer, 0)
    }

    /// As [`Self::inbox`], taking up to `history` samples the publishers
    /// kept when it connects (within the service's history size).
    fn inbox_with_history<T: Debug + ZeroCopySend>(
        &self,
        name: &str,
        buffer: usize,
        history: usize,
    ) -> Result<Inbox<T>, InboxError> {
        let service = self.pubsub::<T>(name)?;
        let buffer = buffer.clamp(1, MAX_BUFFER);
        let history = history
            .min(buffer)
            .min(service.static_config().history_size());
        let subscriber = service
            .subscriber_builder()
            .buffer_size(buffer)
            .history_request(history)
            .create()
            .map_err(|source| InboxError::Subscriber {
                name: name.to_owned(),
                source,
            })?;
        let listener = self
            .event(name)?
            .listener_builder()
            .create()
            .map_err(|source| InboxError::Listener {
                name: name.to_owned(),
                source,
            })?;
        Ok(Inbox {
            name: name.to_owned(),
            service,
            subscriber,
            listener,
        })
    }
}

impl IpcContext {
    /// The sender of `role` on `T`'s service: refused unless the graph
    /// names `role` a publisher of it.
    pub fn publish<T: Topic>(&self, role: Role) -> Result<Outbox<T>, OutboxError> {
        let spec = T::SERVICE.spec();
        if !spec.published_by(role) {
            return Err(GraphError::NotThePublisher {
                service: T::SERVICE,
                role,
            }
            .into());
        }
        self.outbox::<T>(spec.name)
    }

    /// The receiver of `role` on `T`'s service, with the buffer depth and
    /// history the graph gives the subscription: refused unless the graph
    /// names `role` a subscriber. Whether it should wake the process is the
    /// subscription's [`wakes`](shared_types::graph::Subscription::wakes).
    pub fn subscribe<T: Topic>(&self, role: Role) -> Result<Inbox<T>, InboxError> {
        let spec = T::SERVICE.spec();
        let subscription = spec.subscription(role).ok_or(GraphError::NotASubscriber {
            service: T::SERVICE,
            role,
        })?;
        self.inbox_with_history::<T>(spec.name, subscription.buffer, subscription.history)
    }

    /// Publishers and subscribers connected to `T`'s service right now.
    pub fn topic_port_counts<T: Topic>(&self) -> Result<PortCounts, IpcError> {
        Ok(self.port_counts::<T>(T::SERVICE.name())?)
    }

    /// Publishers and subscribers connected to graph service `service`
    /// right now, typed by the graph's message for it.
    pub fn service_port_counts(&self, service: ServiceId) -> Result<PortCounts, IpcError> {
        struct Counts<'a>(&'a IpcContext);
        impl TopicVisitor for Counts<'_> {
            type Output = Result<PortCounts, IpcError>;
            fn visit<T: Topic>(self) -> Self::Output {
                self.0.topic_port_counts::<T>()
            }
        }
        service.visit(Counts(self))
    }

    /// The first of `needs` not met by the ports connected right now, as
    /// a line for the log; `None` when every one is.
    pub fn unmet_readiness(
        &self,
        needs: &[shared_types::graph::Requirement],
    ) -> Result<Option<String>, IpcError> {
        for need in needs {
            let counts = self.service_port_counts(need.service)?;
            if counts.publishers < need.publishers || counts.subscribers < need.subscribers {
                return Ok(Some(format!(
                    "{}: {}/{} publishers, {}/{} subscribers",
                    need.service,
                    counts.publishers,
                    need.publishers,
                    counts.subscribers,
                    need.subscribers
                )));
            }
        }
        Ok(None)
    }
}

/// Ports connected to a service.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PortCounts {
    /// Connected publishers.
    pub publishers: usize,
    /// Connected subscribers.
    pub subscribers: usize,
}

/// Publishes `T` on a data service and wakes its receivers.
#[derive(Debug)]
pub struct Outbox<T: Debug + ZeroCopySend + 'static> {
    name: String,
    service: PortFactory<ipc::Service, T, ()>,
    publisher: Publisher<ipc::Service, T, ()>,
    notifier: Notifier<ipc::Service>,
}

impl<T: Debug + ZeroCopySend + Copy + 'static> Outbox<T> {
    /// Writes `value` into a loaned shared-memory sample, sends it and
    /// notifies the receivers.
    pub fn send(&self, value: &T) -> Result<(), SendError> {
        self.publish(value)?;
        self.notify()
    }

    /// Sends `value` without waking anyone (receivers read it when woken by
    /// another service).
    pub fn publish(&self, value: &T) -> Result<(), SendError> {
        let sample = self
            .publisher
            .loan_uninit()
            .map_err(|source| SendError::Loan {
                name: self.name.clone(),
                source,
            })?;
        sample
            .write_payload(*value)
            .send()
            .map_err(|source| SendError::Send {
                name: self.name.clone(),
                source,
            })?;
        Ok(())
    }

    /// Wakes the receivers.
    pub fn notify(&self) -> Result<(), SendError> {
        self.notifier.notify().map_err(|source| SendError::Notify {
            name: self.name.clone(),
            source,
        })?;
        Ok(())
    }

    /// Number of subscribers connected to the service.
    pub fn subscribers(&self) -> usize {
        self.service.dynamic_config().number_of_subscribers()
    }

    /// Hands the publisher's history to subscribers that connected since
    /// the last send. iceoryx2 does that only on a send or on this call, so
    /// a publisher that sends rarely (episode events) calls it every tick:
    /// a restarted recorder then gets what it missed within a tick, even if
    /// this publisher dies before it sends again. A few microseconds.
    pub fn deliver_history(&self) -> Result<(), SendError> {
        self.publisher
            .update_connections()
            .map_err(|source| SendError::History {
                name: self.name.clone(),
                source,
            })
    }
}

/// Receives `T` from a data service; its listener wakes a WaitSet.
#[derive(Debug)]
pub struct Inbox<T: Debug + ZeroCopySend + 'static> {
    name: String,
    service: PortFactory<ipc::Service, T, ()>,
    subscriber: Subscriber<ipc::Service, T, ()>,
    listener: Listener<ipc::Service>,
}

impl<T: Debug + ZeroCopySend + Copy + 'static> Inbox<T> {
    /// Samples it buffers (the graph's depth for its subscription).
    pub fn buffer_size(&self) -> usize {
        self.subscriber.buffer_size()
    }

    /// The listener to attach to a WaitSet.
    pub fn listener(&self) -> &Listener<ipc::Service> {
        &self.listener
    }

    /// Consumes pending wake-ups; must be called after each wake or the
    /// WaitSet wakes again at once.
    pub fn drain_events(&self) {
        // A failed try_wait means the listener is broken; the next receive
        // reports the real error, so it is safe to ignore here.
        let _ = self.listener.try_wait(|_| {});
    }

    /// Whether a sample is waiting (a broken port says yes, so the
    /// caller's receive reports the error).
    pub fn has_pending(&self) -> bool {
        self.subscriber.has_samples().unwrap_or(true)
    }

    /// The next buffered sample, if any.
    pub fn receive(&self) -> Result<Option<T>, ReceiveError> {
        match self.subscriber.receive() {
            Ok(Some(sample)) => Ok(Some(*sample.payload())),
            Ok(None) => Ok(None),
            Err(source) => Err(self.receive_error(source)),
        }
    }

    fn receive_error(&self, source: iceoryx2::port::ReceiveError) -> ReceiveError {
        ReceiveError {
            name: self.name.clone(),
            source,
        }
    }

    /// Every buffered sample, oldest first, passed to `f`.
    pub fn for_each(&self, mut f: impl FnMut(&T)) -> Result<usize, ReceiveError> {
        let mut n = 0;
        loop {
            match self.subscriber.receive() {
                Ok(Some(sample)) => {
                    f(sample.payload());
                    n += 1;
                }
                Ok(None) => return Ok(n),
                Err(source) => return Err(self.receive_error(source)),
            }
        }
    }

    /// The newest buffered sample, discarding older ones.
    pub fn latest(&self) -> Result<Option<T>, ReceiveError> {
        let mut last = None;
        self.for_each(|v| last = Some(*v))?;
        Ok(last)
    }

    /// Number of publishers connected to the service.
    pub fn publishers(&self) -> usize {
        self.service.dynamic_config().number_of_publishers()
    }

    /// Number of subscribers connected to the service.
    pub fn subscribers(&self) -> usize {
        self.service.dynamic_config().number_of_subscribers()
    }
}

/// The WaitSet type of every service's event loop.
pub type ServiceWaitSet = WaitSet<ipc::Service>;

/// A WaitSet for a process's event loop.
pub fn new_waitset() -> Result<ServiceWaitSet, WaitSetError> {
    WaitSetBuilder::new()
        .create::<ipc::Service>()
        .map_err(WaitSetError::Create)
}

/// SIGINT or SIGTERM was seen. Sticky, because iceoryx2's own check of
/// its signal handler consumes the signal.
static STOP_REQUESTED: AtomicBool = AtomicBool::new(false);

/// Makes SIGINT and SIGTERM set a flag instead of ending the process.
/// iceoryx2 installs that capture only at its first check of the flag (a
/// process's first wait); until then either signal killed the process
/// outright, leaving its node and ports behind, and a launcher killed so
/// while starting its group left the whole group's shared memory. A stop
/// already captured and pending is kept ([`stop_requested`]).
pub fn capture_stop_requests() {
    stop_requested();
}

/// Whether SIGINT or SIGTERM asked this process to stop. A wait cut short
/// by any other signal, or by the process being stopped and continued
/// (SIGSTOP, a debugger, a suspended terminal, then SIGCONT: Linux then
/// fails `epoll_wait` and `nanosleep` with EINTR, which iceoryx2 reports
/// as an interrupt), is not one.
pub fn stop_requested() -> bool {
    if STOP_REQUESTED.load(Ordering::Relaxed) {
        return true;
    }
    let requested = SignalHandler::termination_requested();
    if requested {
        STOP_REQUESTED.store(true, Ordering::Relaxed);
    }
    requested
}

/// Blocks until an attachment of `waitset` fires (or `timeout` passes).
/// Returns false when the process was asked to stop (SIGINT or SIGTERM):
/// the one way every service loop ends. A wait a stall or another signal
/// interrupted returns true, as a timeout would.
pub fn wait_for_events(
    waitset: &WaitSet<ipc::Service>,
    timeout: Option<Duration>,
) -> Result<bool, WaitSetError> {
    let timeout = match (timeout, link_poll()) {
        (t, None) => t,
        (None, Some(poll)) => Some(poll),
        (Some(t), Some(poll)) => Some(t.min(poll)),
    };
    let result = match timeout {
        None => waitset.wait_and_process_once(|_| CallbackProgression::Continue),
        Some(t) => waitset.wait_and_process_once_with_timeout(|_| CallbackProgression::Continue, t),
    }
    .map_err(WaitSetError::Wait)?;
    Ok(match result {
        // iceoryx2 consumed the signal to say so.
        WaitSetRunResult::TerminationRequest => {
            STOP_REQUESTED.store(true, Ordering::Relaxed);
            false
        }
        // EINTR: SIGINT or SIGTERM not yet consumed, or anything else.
        WaitSetRunResult::Interrupt => !stop_requested(),
        WaitSetRunResult::StopRequest | WaitSetRunResult::AllEventsHandled => true,
    })
}

/// How often a stage of a group over two hosts looks at its inboxes
/// without being woken (ns; 0: only when woken).
static LINK_POLL_NS: AtomicU64 = AtomicU64::new(0);

/// Makes every [`wait_for_events`] of this process return after `poll` at
/// the latest, for a stage of a group over two hosts: the link tunnel
/// carries a sample and its wake-up notification separately, and one
/// sent while the tunnel is mid-cycle crosses after its notification, so
/// the stage it woke found nothing and would sleep on with the sample in
/// its inbox. Its loop then takes it at the next look. Zero turns it off.
pub fn set_link_poll(poll: Duration) {
    LINK_POLL_NS.store(
        u64::try_from(poll.as_nanos()).unwrap_or(u64::MAX),
        Ordering::Relaxed,
    );
}

fn link_poll() -> Option<Duration> {
    match LINK_POLL_NS.load(Ordering::Relaxed) {
        0 => None,
        ns => Some(Duration::from_nanos(ns)),
    }
}

/// [`wait_for_events`], after polling `ready` for up to `spin`: a message
/// that comes within the spin is taken without blocking, so the core stays
/// awake instead of halting (on a VM, waking a halted vCPU costs tens of
/// microseconds per hop). The spin yields the core at every poll, so a
/// stage of the same priority on it still runs. A `timeout` counts the
/// spin. Zero `spin`: [`wait_for_events`] at once.
pub fn wait_spinning(
    waitset: &WaitSet<ipc::Service>,
    timeout: Option<Duration>,
    spin: Duration,
    mut ready: impl FnMut() -> bool,
) -> Result<bool, WaitSetError> {
    let mut timeout = timeout;
    if !spin.is_zero() {
        let start = Instant::now();
        let limit = timeout.map_or(spin, |t| t.min(spin));
        if let Some(r) = poll_until(start + limit, &mut ready) {
            return Ok(r);
        }
        timeout = timeout.map(|t| t.saturating_sub(start.elapsed()));
    }
    wait_for_events(waitset, timeout)
}

/// Polls `ready` until `deadline`: Some(true) when it is, Some(false)
/// when the process was asked to stop, None at the deadline.
fn poll_until(deadline: Instant, ready: &mut impl FnMut() -> bool) -> Option<bool> {
    loop {
        if ready() {
            return Some(true);
        }
        if stop_requested() {
            return Some(false);
        }
        if Instant::now() >= deadline {
            return None;
        }
        std::thread::yield_now();
    }
}

/// The wait of a loop whose main message comes once per tick (fixed
/// rate): it polls right after each wake for up to the spin (the next
/// message of the chain, such as the command after an observation), then
/// blocks until a spin before the next paced message is due and polls
/// until a spin after it, then blocks. CPU per tick: at most three spins.
#[derive(Debug, Clone)]
pub struct Spinner {
    period: Duration,
    spin: Duration,
    anchor: Option<Instant>,
}

impl Spinner {
    /// The paced message (one per tick) arrived now.
    pub fn paced(&mut self) {
        self.anchor = Some(Instant::now());
    }

    /// Like [`wait_for_events`] with no timeout (false: stop), polling
    /// `ready` around the expected arrivals. A zero spin blocks at once.
    pub fn wait(
        &self,
        waitset: &WaitSet<ipc::Service>,
        mut ready: impl FnMut() -> bool,
    ) -> Result<bool, WaitSetError> {
        if self.spin.is_zero() {
            return wait_for_events(waitset, None);
        }
        if let Some(r) = poll_until(Instant::now() + self.spin, &mut ready) {
            return Ok(r);
        }
        if let Some(anchor) = self.anchor
            && !self.period.is_zero()
        {
            let now = Instant::now();
            let mut due = anchor + self.period;
            while due + self.spin < now {
                due += self.period;
            }
            let from = due.checked_sub(self.spin).unwrap_or(due);
            if from > now {
                // Until the poll starts, a message that comes wakes us.
                if !wait_for_events(waitset, Some(from - now))? {
                    return Ok(false);
                }
                if ready() {
                    return Ok(true);
                }
            }
            if let Some(r) = poll_until(due + self.spin, &mut ready) {
                return Ok(r);
            }
        }
        wait_for_events(waitset, None)
    }
}

/// Sleeps `duration` on `node`'s clock; false when the process was asked
/// to stop (see [`stop_requested`]; a stall is not a request).
pub fn sleep_unless_stopped(node: &Node<ipc::Service>, duration: Duration) -> bool {
    match node.wait(duration) {
        Ok(()) => true,
        Err(NodeWaitFailure::TerminationRequest) => {
            STOP_REQUESTED.store(true, Ordering::Relaxed);
            false
        }
        Err(NodeWaitFailure::Interrupt) => !stop_requested(),
    }
}

/// What [`remove_stale_nodes`] found.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StaleCleanup {
    /// Nodes of dead processes whose resources were removed.
    pub removed: usize,
    /// Nodes still alive.
    pub alive: usize,
}

/// Removes the resources of every dead node under `prefix` (processes that
/// were killed without cleaning up) and counts the living ones.
pub fn remove_stale_nodes(prefix: &str) -> Result<StaleCleanup, NodeListError> {
    let config = run_config(prefix)?;
    let mut dead = Vec::new();
    let mut alive = 0;
    Node::<ipc::Service>::list(&config, |state| {
        match state {
            NodeState::Dead(view) => dead.push(view),
            NodeState::Alive(_) => alive += 1,
            _ => {}
        }
        CallbackProgression::Continue
    })
    .map_err(NodeListError::List)?;
    let mut removed = 0;
    for view in dead {
        if view.try_remove_stale_resources().is_ok() {
            removed += 1;
        }
    }
    Ok(StaleCleanup { removed, alive })
}

/// Number of nodes (alive or not) registered under `prefix`.
pub fn count_nodes(prefix: &str) -> Result<usize, NodeListError> {
    let config = run_config(prefix)?;
    let mut n = 0;
    Node::<ipc::Service>::list(&config, |_| {
        n += 1;
        CallbackProgression::Continue
    })
    .map_err(NodeListError::List)?;
    Ok(n)
}

/// Removes what is left of a finished run under `prefix`: the shared memory
/// files iceoryx2 keeps per prefix after its last node closed (its global
/// management segment) and the run's discovery directory. Refuses while a
/// node under the prefix is still alive. Returns the number of paths removed.
pub fn remove_run_resources(prefix: &str) -> Result<usize, CleanupError> {
    let cleanup = remove_stale_nodes(prefix)?;
    if cleanup.alive > 0 {
        return Err(CleanupError::StillAlive {
            prefix: prefix.to_owned(),
            alive: cleanup.alive,
        });
    }
    let mut removed = 0;
    for path in shared_memory_files(prefix) {
        if std::fs::remove_file(&path).is_ok() {
            removed += 1;
        }
    }
    if std::fs::remove_dir_all(format!("/tmp/iceoryx2/{prefix}")).is_ok() {
        removed += 1;
    }
    Ok(removed)
}

/// Paths in `/dev/shm` that belong to runs under `prefix` (for checks that
/// a shutdown left nothing behind).
pub fn shared_memory_files(prefix: &str) -> Vec<std::path::PathBuf> {
    let Ok(dir) = std::fs::read_dir("/dev/shm") else {
        return Vec::new();
    };
    dir.filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with(prefix))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::Tick;

    fn prefix(tag: &str) -> String {
        format!("tlpt_{tag}_{}_", std::process::id())
    }

    #[test]
    fn outbox_reaches_inbox_and_wakes_it() {
        let p = prefix("rt");
        let ctx = IpcContext::new("t", &p).expect("node");
        let tx = ctx.outbox::<Tick>(services::TICK).expect("outbox");
        let rx = ctx.inbox::<Tick>(services::TICK, 4).expect("inbox");
        assert_eq!(tx.subscribers(), 1);
        let mut tick = Tick::default();
        for n in 0..3 {
            tick.tick = n;
            tx.send(&tick).expect("send");
        }
        let mut woken = 0;
        rx.listener().try_wait(|_| woken += 1).expect("wait");
        assert!(woken >= 1);
        assert_eq!(rx.latest().expect("rx").map(|t| t.tick), Some(2));
        assert_eq!(rx.receive().expect("rx"), None);
        assert!(
            remove_run_resources(&p).is_err(),
            "refuses while the node lives"
        );
        drop((tx, rx, ctx));
        remove_run_resources(&p).expect("cleanup");
        assert!(
            shared_memory_files(&p).is_empty(),
            "{:?}",
            shared_memory_files(&p)
        );
        assert!(!std::path::Path::new(&format!("/tmp/iceoryx2/{p}")).exists());
    }

    #[test]
    fn a_spinning_wait_takes_what_is_pending_and_otherwise_blocks_to_its_timeout() {
        let p = prefix("spin");
        let ctx = IpcContext::new("t", &p).expect("node");
        let tx = ctx.outbox::<Tick>(services::TICK).expect("outbox");
        let rx = ctx.inbox::<Tick>(services::TICK, 4).expect("inbox");
        let waitset = new_waitset().expect("waitset");
        let _guard = waitset.attach_notification(rx.listener()).expect("attach");
        assert!(!rx.has_pending());
        // Nothing comes: the spin, then the block, end at the timeout.
        let spin = Duration::from_micros(300);
        let timeout = Some(Duration::from_millis(20));
        let start = Instant::now();
        assert!(wait_spinning(&waitset, timeout, spin, || rx.has_pending()).expect("wait"));
        assert!(start.elapsed() >= Duration::from_millis(20));
        assert!(!rx.has_pending());
        // A sample waiting: taken during the spin, long before the timeout.
        tx.send(&Tick::default()).expect("send");
        assert!(rx.has_pending());
        let timeout = Some(Duration::from_secs(30));
        let start = Instant::now();
        assert!(wait_spinning(&waitset, timeout, spin, || rx.has_pending()).expect("wait"));
        assert!(start.elapsed() < Duration::from_secs(30));
        assert_eq!(rx.receive().expect("rx").map(|t| t.tick), Some(0));
        rx.drain_events();
        drop(_guard);
        drop((tx, rx, waitset, ctx));
        remove_run_resources(&p).expect("cleanup");
    }

    #[test]
    fn a_spinner_returns_only_with_a_message_pending_on_or_off_its_schedule() {
        let p = prefix("spnr");
        let mut ctx = IpcContext::new("t", &p).expect("node");
        ctx.set_spin(Duration::from_micros(500), Duration::from_millis(20));
        let rx = ctx.inbox::<Tick>(services::TICK, 4).expect("inbox");
        let waitset = new_waitset().expect("waitset");
        let _guard = waitset.attach_notification(rx.listener()).expect("attach");
        let (ready_tx, ready_rx) = std::sync::mpsc::channel();
        let sender_prefix = p.clone();
        let start = Instant::now();
        // One message on the schedule (a period after the paced one), one
        // between two due times, where the spinner blocks.
        let offsets = [Duration::from_millis(20), Duration::from_millis(50)];
        let sender = std::thread::spawn(move || {
            let ctx = IpcContext::new("s", &sender_prefix).expect("sender node");
            let tx = ctx.outbox::<Tick>(services::TICK).expect("outbox");
            ready_tx.send(()).expect("ready");
            for (n, at) in offsets.iter().enumerate() {
                std::thread::sleep(at.saturating_sub(start.elapsed()));
                let tick = Tick {
                    tick: n as u64,
                    ..Tick::default()
                };
                tx.send(&tick).expect("send");
            }
            std::thread::sleep(Duration::from_millis(50));
        });
        ready_rx.recv().expect("sender up");
        let mut spinner = ctx.spinner();
        spinner.paced();
        for (n, at) in offsets.iter().enumerate() {
            assert!(spinner.wait(&waitset, || rx.has_pending()).expect("wait"));
            assert!(
                start.elapsed() >= *at,
                "returned before message {n} was sent"
            );
            assert_eq!(rx.receive().expect("rx").map(|t| t.tick), Some(n as u64));
            rx.drain_events();
        }
        sender.join().expect("sender");
        drop(_guard);
        drop((rx, waitset, ctx));
        remove_run_resources(&p).expect("cleanup");
    }

    #[test]
    fn a_late_subscriber_gets_the_history_once_it_is_delivered() {
        // A restarted recorder subscribes after the episode's end went out;
        // the driver sends no other event until the next end.
        let p = prefix("hist");
        let ctx = IpcContext::new("t", &p).expect("node");
        let events = ctx
            .outbox::<shared_types::EpisodeEvent>(services::EPISODE_EVENT)
            .expect("outbox");
        let end = shared_types::EpisodeEvent {
            episode: 1,
            ..Default::default()
        };
        events.send(&end).expect("send");
        let late = ctx
            .inbox_with_history::<shared_types::EpisodeEvent>(services::EPISODE_EVENT, 16, 16)
            .expect("inbox");
        assert_eq!(late.receive().expect("rx"), None, "not before delivery");
        events.deliver_history().expect("deliver");
        assert_eq!(late.receive().expect("rx").map(|e| e.episode), Some(1));
        drop((events, late, ctx));
        remove_run_resources(&p).expect("cleanup");
    }

    extern "C" fn do_nothing(_: libc::c_int) {}

    #[test]
    fn a_wait_another_signal_cuts_short_is_not_a_stop_request() {
        // What a SIGSTOP/SIGCONT stall does to a waiting service, with a
        // signal a test can send to one thread: epoll_wait fails with EINTR.
        let waitset = new_waitset().expect("waitset");
        let _guard = waitset
            .attach_interval(Duration::from_secs(10))
            .expect("interval");
        // SAFETY: a handler that does nothing, for SIGUSR1 only.
        unsafe { libc::signal(libc::SIGUSR1, do_nothing as *const () as libc::sighandler_t) };
        // SAFETY: the calling thread's own handle.
        let waiter = unsafe { libc::pthread_self() };
        let poke = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(100));
            // SAFETY: the waiting thread lives until this thread is joined.
            unsafe { libc::pthread_kill(waiter, libc::SIGUSR1) };
        });
        let start = std::time::Instant::now();
        let go_on = wait_for_events(&waitset, Some(Duration::from_secs(10))).expect("wait");
        poke.join().expect("poke");
        assert!(
            start.elapsed() < Duration::from_secs(9),
            "the signal did not cut the wait short"
        );
        assert!(go_on, "an interrupted wait ended the loop");
        assert!(!stop_requested());
    }

    #[test]
    fn prefixes_isolate_runs() {
        let a = IpcContext::new("a", &prefix("iso_a")).expect("node a");
        let b = IpcContext::new("b", &prefix("iso_b")).expect("node b");
        let tx = a.outbox::<Tick>(services::TICK).expect("outbox");
        let rx = b.inbox::<Tick>(services::TICK, 4).expect("inbox");
        tx.send(&Tick::default()).expect("send");
        assert_eq!(rx.receive().expect("rx"), None);
        assert_eq!(tx.subscribers(), 0);
        drop((tx, rx, a, b));
        remove_run_resources(&prefix("iso_a")).expect("cleanup a");
        remove_run_resources(&prefix("iso_b")).expect("cleanup b");
    }

    #[test]
    fn a_publisher_over_the_limit_can_be_matched() {
        let p = prefix("maxpub");
        let ctx = IpcContext::new("t", &p).expect("node");
        let ports: Vec<_> = (0..MAX_PUBLISHERS)
            .map(|_| ctx.outbox::<Tick>(services::TICK).expect("outbox"))
            .collect();
        let e = ctx
            .outbox::<Tick>(services::TICK)
            .expect_err("one too many");
        assert!(
            matches!(
                e,
                OutboxError::Publisher {
                    source: iceoryx2::port::publisher::PublisherCreateError::ExceedsMaxSupportedPublishers,
                    ..
                }
            ),
            "{e:?}"
        );
        assert!(
            std::error::Error::source(&e).is_some(),
            "keeps iceoryx2's error"
        );
        drop((ports, ctx));
        remove_run_resources(&p).expect("cleanup");
    }

    #[test]
    fn ports_are_checked_against_the_graph() {
        let p = prefix("graph");
        let ctx = IpcContext::new("t", &p).expect("node");
        let e = ctx
            .subscribe::<Tick>(Role::Operator)
            .expect_err("the operator does not read ticks");
        assert!(
            matches!(e, InboxError::Graph(GraphError::NotASubscriber { .. })),
            "{e:?}"
        );
        let e = ctx
            .publish::<Tick>(Role::Driver)
            .expect_err("the driver does not tick");
        assert!(
            matches!(e, OutboxError::Graph(GraphError::NotThePublisher { .. })),
            "{e:?}"
        );
        let tx = ctx.publish::<Tick>(Role::Clock).expect("the clock ticks");
        let rx = ctx
            .subscribe::<Tick>(Role::Driver)
            .expect("the driver reads ticks");
        // The graph's depth, not one of the caller's.
        let depth = ServiceId::Tick
            .spec()
            .subscription(Role::Driver)
            .map(|s| s.buffer);
        assert_eq!(Some(rx.buffer_size()), depth);
        tx.send(&Tick::default()).expect("send");
        assert!(rx.latest().expect("rx").is_some());
        let counts = ctx.topic_port_counts::<Tick>().expect("counts");
        assert_eq!((counts.publishers, counts.subscribers), (1, 1));
        assert_eq!(
            ctx.service_port_counts(ServiceId::Tick).expect("counts"),
            counts
        );
        drop((tx, rx, ctx));
        remove_run_resources(&p).expect("cleanup");
    }

    #[test]
    fn bad_prefix_is_a_clear_error() {
        let e = IpcContext::new("x", "bad/prefix").expect_err("must fail");
        assert!(e.to_string().contains("invalid iceoryx2 prefix"), "{e}");
    }

    #[test]
    fn the_longest_prefix_works_and_a_longer_one_is_refused_up_front() {
        let longest = format!("tl{}_", "x".repeat(MAX_PREFIX_LEN - 3));
        assert_eq!(longest.len(), MAX_PREFIX_LEN);
        let ctx = IpcContext::new("x", &longest).expect("the longest prefix");
        // A listener is what a too-long prefix breaks.
        ctx.inbox::<u64>("teleop/prefix-probe", 1)
            .expect("a listener under the longest prefix");
        drop(ctx);
        let _ = remove_run_resources(&longest);
        let e = IpcContext::new("x", &format!("{longest}y")).expect_err("too long");
        assert!(e.to_string().contains("at most 28"), "{e}");
    }
}
