//! Ports opened by a service id known only at run time, as a generic
//! runner opens a stage's inputs and outputs from the graph: the typed
//! [`Inbox`] / [`Outbox`] of the service's topic behind one object that
//! speaks [`Message`].

use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::ipc;
use shared_types::graph::{Message, Role, ServiceId, Topic, TopicVisitor};

use super::{Inbox, InboxError, IpcContext, Outbox, OutboxError, ReceiveError, SendError};

/// The receiving end of one service, whatever its topic.
pub trait AnyInbox {
    /// Its service.
    fn service(&self) -> ServiceId;
    /// The listener to attach to a WaitSet.
    fn listener(&self) -> &Listener<ipc::Service>;
    /// Consumes pending wake-ups (see [`Inbox::drain_events`]).
    fn drain_events(&self);
    /// Whether a sample is waiting.
    fn has_pending(&self) -> bool;
    /// Appends every buffered sample to `into`, oldest first; how many.
    fn receive_all(&self, into: &mut Vec<Message>) -> Result<usize, ReceiveError>;
}

/// The sending end of one service, whatever its topic.
pub trait AnyOutbox {
    /// Its service.
    fn service(&self) -> ServiceId;
    /// Sends `message`, waking the subscribers when the graph says the
    /// service notifies.
    ///
    /// # Panics
    /// If `message` is not of its service: the runner routes by
    /// [`Message::service`], so that is a bug of the runner.
    fn send(&self, message: &Message) -> Result<(), SendError>;
    /// Subscribers connected now.
    fn subscribers(&self) -> usize;
    /// Hands the service's history to subscribers that connected since the
    /// last send (see [`Outbox::deliver_history`]).
    fn deliver_history(&self) -> Result<(), SendError>;
}

impl<T: Topic> AnyInbox for Inbox<T> {
    fn service(&self) -> ServiceId {
        T::SERVICE
    }
    fn listener(&self) -> &Listener<ipc::Service> {
        Inbox::listener(self)
    }
    fn drain_events(&self) {
        Inbox::drain_events(self);
    }
    fn has_pending(&self) -> bool {
        Inbox::has_pending(self)
    }
    fn receive_all(&self, into: &mut Vec<Message>) -> Result<usize, ReceiveError> {
        self.for_each(|m| into.push(m.into_message()))
    }
}

impl<T: Topic> AnyOutbox for Outbox<T> {
    fn service(&self) -> ServiceId {
        T::SERVICE
    }
    fn send(&self, message: &Message) -> Result<(), SendError> {
        let Some(value) = T::from_message(message) else {
            panic!(
                "a {} message routed to the {} outbox",
                message.service(),
                T::SERVICE
            );
        };
        if T::SERVICE.spec().notifies {
            Outbox::send(self, value)
        } else {
            self.publish(value)
        }
    }
    fn subscribers(&self) -> usize {
        Outbox::subscribers(self)
    }
    fn deliver_history(&self) -> Result<(), SendError> {
        Outbox::deliver_history(self)
    }
}

struct Subscribe<'a> {
    ctx: &'a IpcContext,
    role: Role,
}

impl TopicVisitor for Subscribe<'_> {
    type Output = Result<Box<dyn AnyInbox>, InboxError>;
    fn visit<T: Topic>(self) -> Self::Output {
        Ok(Box::new(self.ctx.subscribe::<T>(self.role)?))
    }
}

struct Publish<'a> {
    ctx: &'a IpcContext,
    role: Role,
}

impl TopicVisitor for Publish<'_> {
    type Output = Result<Box<dyn AnyOutbox>, OutboxError>;
    fn visit<T: Topic>(self) -> Self::Output {
        Ok(Box::new(self.ctx.publish::<T>(self.role)?))
    }
}

impl IpcContext {
    /// [`IpcContext::subscribe`] to `service`'s topic, chosen at run time.
    pub fn subscribe_any(
        &self,
        service: ServiceId,
        role: Role,
    ) -> Result<Box<dyn AnyInbox>, InboxError> {
        service.visit(Subscribe { ctx: self, role })
    }

    /// [`IpcContext::publish`] on `service`'s topic, chosen at run time.
    pub fn publish_any(
        &self,
        service: ServiceId,
        role: Role,
    ) -> Result<Box<dyn AnyOutbox>, OutboxError> {
        service.visit(Publish { ctx: self, role })
    }
}
