//! What can go wrong at each iceoryx2 operation of [`crate::ipc`]: one
//! error type per operation, each keeping iceoryx2's own error as its
//! [`source`](std::error::Error::source), so a caller can match on exactly
//! what failed (a publisher refused because the service has
//! [`MAX_PUBLISHERS`](crate::ipc::MAX_PUBLISHERS) already is
//! `OutboxError::Publisher { source: PublisherCreateError::ExceedsMaxSupportedPublishers, .. }`).
//! [`IpcError`] gathers them for callers that do several operations.

use iceoryx2::node::{NodeCreationFailure, NodeListFailure};
use iceoryx2::port::listener::ListenerCreateError;
use iceoryx2::port::notifier::{NotifierCreateError, NotifierNotifyError};
use iceoryx2::port::publisher::PublisherCreateError;
use iceoryx2::port::subscriber::SubscriberCreateError;
use iceoryx2::port::update_connections::ConnectionFailure;
use iceoryx2::port::{LoanError, ReceiveError as IoxReceiveError, SendError as IoxSendError};
use iceoryx2::prelude::SemanticStringError;
use iceoryx2::service::builder::event::EventOpenOrCreateError;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenOrCreateError;
use iceoryx2::service::service_name::ServiceNameError;
use iceoryx2::waitset::{WaitSetCreateError, WaitSetRunError};
use shared_types::graph::{Role, ServiceId};

/// The run's iceoryx2 configuration could not be made ([`crate::ipc::run_config`]).
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The prefix is not a valid iceoryx2 file name.
    #[error("invalid iceoryx2 prefix {prefix:?}")]
    InvalidPrefix {
        /// The prefix given.
        prefix: String,
        /// iceoryx2's error.
        #[source]
        source: SemanticStringError,
    },
    /// The prefix is too long for the socket paths built from it.
    #[error(
        "iceoryx2 prefix {prefix:?} is {len} bytes long; at most {max} (the event sockets' paths under /tmp/iceoryx2/<prefix>/ must fit in 108 bytes)"
    )]
    PrefixTooLong {
        /// The prefix given.
        prefix: String,
        /// Its length.
        len: usize,
        /// The longest allowed.
        max: usize,
    },
    /// The root path made from the prefix is not a valid path.
    #[error("invalid iceoryx2 root path {path:?}")]
    InvalidRootPath {
        /// The root path.
        path: String,
        /// iceoryx2's error.
        #[source]
        source: SemanticStringError,
    },
}

/// The process's iceoryx2 node could not be created
/// ([`crate::ipc::IpcContext::new`]).
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// The run's configuration is invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The node name is not valid.
    #[error("invalid node name {name:?}")]
    InvalidName {
        /// The name given.
        name: String,
        /// iceoryx2's error.
        #[source]
        source: SemanticStringError,
    },
    /// iceoryx2 refused to create the node.
    #[error("creating iceoryx2 node {name}")]
    Create {
        /// The node's name.
        name: String,
        /// iceoryx2's error.
        #[source]
        source: NodeCreationFailure,
    },
}

/// A data service or its event service could not be opened or created.
#[derive(Debug, thiserror::Error)]
pub enum ServiceError {
    /// The name is not a valid iceoryx2 service name.
    #[error("invalid service name {name:?}")]
    InvalidName {
        /// The name given.
        name: String,
        /// iceoryx2's error.
        #[source]
        source: ServiceNameError,
    },
    /// The publish-subscribe service could not be opened or created (for
    /// instance another message type under the same name).
    #[error("opening service {name}")]
    PublishSubscribe {
        /// The service.
        name: String,
        /// iceoryx2's error.
        #[source]
        source: PublishSubscribeOpenOrCreateError,
    },
    /// The companion event service could not be opened or created.
    #[error("opening event service {name}")]
    Event {
        /// The event service.
        name: String,
        /// iceoryx2's error.
        #[source]
        source: EventOpenOrCreateError,
    },
}

/// A port asked for through the graph
/// ([`crate::ipc::IpcContext::publish`], [`crate::ipc::IpcContext::subscribe`])
/// is not what [`shared_types::graph`] declares.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum GraphError {
    /// The role does not publish the service.
    #[error("{role} does not publish {service} (see shared_types::graph)")]
    NotThePublisher {
        /// The service.
        service: ServiceId,
        /// The role that asked.
        role: Role,
    },
    /// The role does not subscribe to the service.
    #[error("{role} does not subscribe to {service} (see shared_types::graph)")]
    NotASubscriber {
        /// The service.
        service: ServiceId,
        /// The role that asked.
        role: Role,
    },
}

/// A sender ([`crate::ipc::Outbox`]) could not be created.
#[derive(Debug, thiserror::Error)]
pub enum OutboxError {
    /// The service could not be opened.
    #[error(transparent)]
    Service(#[from] ServiceError),
    /// The graph does not declare this publisher.
    #[error(transparent)]
    Graph(#[from] GraphError),
    /// iceoryx2 refused the publisher (for instance
    /// `ExceedsMaxSupportedPublishers` while two drivers overlap).
    #[error("creating publisher on {name}")]
    Publisher {
        /// The service.
        name: String,
        /// iceoryx2's error.
        #[source]
        source: PublisherCreateError,
    },
    /// iceoryx2 refused the notifier on the event service.
    #[error("creating notifier on {name}")]
    Notifier {
        /// The service.
        name: String,
        /// iceoryx2's error.
        #[source]
        source: NotifierCreateError,
    },
}

/// A receiver ([`crate::ipc::Inbox`]) could not be created.
#[derive(Debug, thiserror::Error)]
pub enum InboxError {
    /// The service could not be opened.
    #[error(transparent)]
    Service(#[from] ServiceError),
    /// The graph does not declare this subscriber.
    #[error(transparent)]
    Graph(#[from] GraphError),
    /// iceoryx2 refused the subscriber (for instance
    /// `ExceedsMaxSupportedSubscribers`).
    #[error("creating subscriber on {name}")]
    Subscriber {
        /// The service.
        name: String,
        /// iceoryx2's error.
        #[source]
        source: SubscriberCreateError,
    },
    /// iceoryx2 refused the listener on the event service.
    #[error("creating listener on {name}")]
    Listener {
        /// The service.
        name: String,
        /// iceoryx2's error.
        #[source]
        source: ListenerCreateError,
    },
}

/// A message could not be sent, or its receivers not woken
/// ([`crate::ipc::Outbox::send`], `publish`, `notify`).
#[derive(Debug, thiserror::Error)]
pub enum SendError {
    /// No shared-memory sample could be loaned.
    #[error("loaning a sample on {name}")]
    Loan {
        /// The service.
        name: String,
        /// iceoryx2's error.
        #[source]
        source: LoanError,
    },
    /// The sample could not be delivered.
    #[error("sending on {name}")]
    Send {
        /// The service.
        name: String,
        /// iceoryx2's error.
        #[source]
        source: IoxSendError,
    },
    /// The receivers could not be notified.
    #[error("notifying on {name}")]
    Notify {
        /// The service.
        name: String,
        /// iceoryx2's error.
        #[source]
        source: NotifierNotifyError,
    },
    /// The publisher's history could not be handed to a new subscriber.
    #[error("delivering the history of {name}")]
    History {
        /// The service.
        name: String,
        /// iceoryx2's error.
        #[source]
        source: ConnectionFailure,
    },
}

/// A sample could not be received ([`crate::ipc::Inbox::receive`] and the
/// methods built on it).
#[derive(Debug, thiserror::Error)]
#[error("receiving on {name}")]
pub struct ReceiveError {
    /// The service.
    pub name: String,
    /// iceoryx2's error.
    #[source]
    pub source: IoxReceiveError,
}

/// A WaitSet could not be created or waited on.
#[derive(Debug, thiserror::Error)]
pub enum WaitSetError {
    /// iceoryx2 refused the WaitSet ([`crate::ipc::new_waitset`]).
    #[error("creating a WaitSet")]
    Create(#[source] WaitSetCreateError),
    /// Waiting failed ([`crate::ipc::wait_for_events`]).
    #[error("waiting on a WaitSet")]
    Wait(#[source] WaitSetRunError),
}

/// The nodes of a run could not be listed
/// ([`crate::ipc::remove_stale_nodes`], [`crate::ipc::count_nodes`]).
#[derive(Debug, thiserror::Error)]
pub enum NodeListError {
    /// The run's configuration is invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// iceoryx2 could not list the nodes.
    #[error("listing iceoryx2 nodes")]
    List(#[source] NodeListFailure),
}

/// A run's resources could not be removed ([`crate::ipc::remove_run_resources`]).
#[derive(Debug, thiserror::Error)]
pub enum CleanupError {
    /// The nodes could not be listed.
    #[error(transparent)]
    List(#[from] NodeListError),
    /// Nodes of the run are still alive.
    #[error("removing the resources of run {prefix}: {alive} node(s) still alive")]
    StillAlive {
        /// The run's prefix.
        prefix: String,
        /// Nodes alive.
        alive: usize,
    },
}

/// Any error of [`crate::ipc`], for callers that do several operations.
#[derive(Debug, thiserror::Error)]
pub enum IpcError {
    /// See [`ConfigError`].
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// See [`NodeError`].
    #[error(transparent)]
    Node(#[from] NodeError),
    /// See [`ServiceError`].
    #[error(transparent)]
    Service(#[from] ServiceError),
    /// See [`GraphError`].
    #[error(transparent)]
    Graph(#[from] GraphError),
    /// See [`OutboxError`].
    #[error(transparent)]
    Outbox(#[from] OutboxError),
    /// See [`InboxError`].
    #[error(transparent)]
    Inbox(#[from] InboxError),
    /// See [`SendError`].
    #[error(transparent)]
    Send(#[from] SendError),
    /// See [`ReceiveError`].
    #[error(transparent)]
    Receive(#[from] ReceiveError),
    /// See [`WaitSetError`].
    #[error(transparent)]
    WaitSet(#[from] WaitSetError),
    /// See [`NodeListError`].
    #[error(transparent)]
    NodeList(#[from] NodeListError),
    /// See [`CleanupError`].
    #[error(transparent)]
    Cleanup(#[from] CleanupError),
}
