//! The contract between a stage and its runners: a stage handles one
//! message of the graph at a time and sends what it answers into an
//! [`Outgoing`]; which messages reach it, and where what it sends goes, is
//! the graph's ([`shared_types::graph`]), never the stage's.

use shared_types::graph::{Message, Role, ServiceId, Topic};

/// A stage of the process group, as every runner drives it.
///
/// Its inputs are the services the graph subscribes its [`Stage::role`]
/// to, its outputs those the graph lets the role publish: a runner hands
/// it each message of its inputs ([`Stage::on_message`], messages of a
/// service it does not act on are ignored) and delivers what it sends to
/// the subscribers the graph names.
pub trait Stage {
    /// Its role in the graph.
    fn role(&self) -> Role;

    /// The roles of the group it runs in, once before the first message
    /// (ik-blend asks the agent only when an assist is there).
    fn on_group(&mut self, _roles: &[Role]) {}

    /// Once after [`Stage::on_group`], before the first message: what it
    /// must say before anything comes (a driver that replaces one that
    /// died announces the episode it could not go on with).
    fn on_start(&mut self, _out: &mut Outgoing) {}

    /// Whether it takes `service`'s messages, of those the graph
    /// subscribes its role to (default: all). The surrogate operator
    /// leaves the device samples to the device bridge of the same role.
    fn takes(&self, _service: ServiceId) -> bool {
        true
    }

    /// Handles one message of a service it subscribes to.
    fn on_message(&mut self, message: &Message, out: &mut Outgoing);

    /// What it sent for the message it handled last is out (published, or
    /// queued for delivery in one process): the place for work that must
    /// not hold its answers back (the driver steps the coming period's
    /// physics once the command's receipt is on its way to the clock, and
    /// sends the viewers' poses once the observation is), and for what
    /// follows from it.
    fn on_sent(&mut self, _out: &mut Outgoing) {}

    /// The service whose message it waits for before it can finish the
    /// message it handled last (ik-blend, the agent's reply), if any: the
    /// runner then delivers that message or, when none comes by the
    /// runner's deadline, calls [`Stage::on_deadline`].
    fn awaiting(&self) -> Option<ServiceId> {
        None
    }

    /// What it waited for did not come in time.
    fn on_deadline(&mut self, _out: &mut Outgoing) {}

    /// The run is over (a process runner's stop): a place to report what
    /// it counted.
    fn on_stop(&mut self) {}
}

/// Where a stage sends its messages during one call.
#[derive(Debug)]
pub struct Outgoing {
    role: Role,
    sent: Vec<Message>,
}

impl Outgoing {
    /// An empty outbox for `role`'s messages.
    pub fn new(role: Role) -> Self {
        Self {
            role,
            sent: Vec::new(),
        }
    }

    /// Sends `message` on its topic's service.
    ///
    /// # Panics
    /// If the graph does not let the role publish that service: the stage
    /// and the graph disagree, which is a bug in one of them.
    pub fn send<T: Topic>(&mut self, message: T) {
        assert!(
            T::SERVICE.spec().published_by(self.role),
            "{} sent on {}, which the graph does not let it publish",
            self.role,
            T::SERVICE
        );
        self.sent.push(message.into_message());
    }

    /// What was sent, in order, leaving the outbox empty.
    pub fn take(&mut self) -> Vec<Message> {
        std::mem::take(&mut self.sent)
    }

    /// What was sent, in order, leaving the outbox empty and its room for
    /// the next call (a runner that reuses one outbox allocates once).
    pub fn drain(&mut self) -> std::vec::Drain<'_, Message> {
        self.sent.drain(..)
    }
}
