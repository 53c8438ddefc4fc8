//! The generic process runner: one [`Stage`] in its own process. Its ports
//! come from the graph (every service the graph subscribes its role to and
//! lets it publish), the subscriptions that wake it go on its WaitSet, and
//! each wake-up hands the stage what came, the messages that do not wake it
//! first (the tick's observation is there when its input comes). What the
//! stage sends is stamped with its hop and the stamps of what led to it, and
//! published; a stage that awaits an answer gets it, or its deadline, before
//! the next message.
//!
//! The in-process runner (`teleop_stage_kit::in_process`) delivers the same
//! messages to the same stages in the same order in a lockstep run, so both
//! give the same episodes.

use core::time::Duration;

use anyhow::{Context, Result, bail};
use shared_types::graph::{Flow, Message, Role, ServiceId};
use shared_types::{StageStamps, monotonic_ns};
use teleop_runtime::ipc::{
    AnyInbox, AnyOutbox, IpcContext, ServiceWaitSet, new_waitset, wait_spinning,
};
use teleop_stage_kit::{Outgoing, Stage};

/// How the runner drives its stage.
#[derive(Debug, Clone, Copy, Default)]
pub struct RunnerOptions {
    /// How long a stage that awaits an answer ([`Stage::awaiting`]) waits
    /// for it before [`Stage::on_deadline`]; also the deadline its request
    /// carries on the wire.
    pub reply_deadline: Duration,
}

/// One input port and whether its messages wake the stage.
struct Input {
    port: Box<dyn AnyInbox>,
    wakes: bool,
}

/// The stage with its outputs, and the stamps of the message chain it is
/// in (the message it was handed and what it sent since).
struct Driven<'a> {
    stage: &'a mut dyn Stage,
    outputs: Vec<Box<dyn AnyOutbox>>,
    out: Outgoing,
    carried: StageStamps,
    deadline_ns: u64,
    reply_deadline_ns: u64,
}

/// Runs `stage` until SIGINT/SIGTERM (or a stop the launcher sends), then
/// calls its [`Stage::on_stop`].
pub fn run(ctx: &IpcContext, stage: &mut dyn Stage, options: RunnerOptions) -> Result<()> {
    let role = stage.role();
    let mut inputs = Vec::new();
    for id in ServiceId::ALL {
        if let Some(sub) = id.spec().subscription(role)
            && stage.takes(id)
        {
            let port = ctx
                .subscribe_any(id, role)
                .with_context(|| format!("{role} subscribing to {id}"))?;
            inputs.push(Input {
                port,
                wakes: sub.wakes,
            });
        }
    }
    // Context before triggers (a stable sort keeps the graph's order).
    inputs.sort_by_key(|i| i.wakes);
    let mut outputs = Vec::new();
    for id in ServiceId::ALL {
        if id.spec().published_by(role) {
            let port = ctx
                .publish_any(id, role)
                .with_context(|| format!("{role} publishing {id}"))?;
            outputs.push(port);
        }
    }

    let waitset = new_waitset().with_context(|| format!("creating {role}'s WaitSet"))?;
    // One WaitSet per waking input, for the wait of a stage that awaits it.
    let await_sets = inputs
        .iter()
        .filter(|i| i.wakes)
        .map(|i| Ok((i.port.service(), new_waitset()?)))
        .collect::<Result<Vec<(ServiceId, ServiceWaitSet)>, teleop_runtime::ipc::WaitSetError>>()
        .with_context(|| format!("creating {role}'s reply WaitSets"))?;
    let mut guards = Vec::new();
    for input in inputs.iter().filter(|i| i.wakes) {
        let service = input.port.service();
        guards.push(
            waitset
                .attach_notification(input.port.listener())
                .with_context(|| format!("attaching {service} to {role}'s WaitSet"))?,
        );
        let (_, set) = await_sets
            .iter()
            .find(|(s, _)| *s == service)
            .expect("one per waking input");
        guards.push(
            set.attach_notification(input.port.listener())
                .with_context(|| format!("attaching {service} to its reply WaitSet"))?,
        );
    }

    let mut driven = Driven {
        stage,
        outputs,
        out: Outgoing::new(role),
        carried: StageStamps::default(),
        deadline_ns: 0,
        reply_deadline_ns: options.reply_deadline.as_nanos() as u64,
    };
    let (mut group, mut now_group) = (Vec::with_capacity(4), Vec::with_capacity(4));
    driven.connected_group(&mut group);
    driven.stage.on_group(&group);

    let mut batch = Vec::with_capacity(16);
    let mut answers = Vec::with_capacity(8);
    let mut spinner = ctx.spinner();
    let pending = |inputs: &[Input]| inputs.iter().any(|i| i.wakes && i.port.has_pending());
    loop {
        if !spinner.wait(&waitset, || pending(&inputs))? {
            break;
        }
        driven.connected_group(&mut now_group);
        if now_group != group {
            std::mem::swap(&mut group, &mut now_group);
            driven.stage.on_group(&group);
        }
        let mut woke = false;
        for input in &inputs {
            input.port.drain_events();
            let n = input.port.receive_all(&mut batch)?;
            woke |= input.wakes && n > 0;
        }
        if woke {
            spinner.paced();
        }
        for message in batch.drain(..) {
            driven.hand(&message)?;
            while let Some(awaited) = driven.stage.awaiting() {
                let Some(input) = inputs.iter().find(|i| i.port.service() == awaited) else {
                    bail!("{role} awaits {awaited}, which does not wake it");
                };
                let (_, set) = await_sets
                    .iter()
                    .find(|(s, _)| *s == awaited)
                    .expect("one per waking input");
                driven.await_answer(input, set, ctx.spin(), &mut answers)?;
            }
        }
    }
    driven.stage.on_stop();
    Ok(())
}

impl Driven<'_> {
    /// Its role and the roles that take what it sends only on demand and
    /// are connected now (ik-blend asks the assist only while one is),
    /// into `roles` (kept, so a wake-up allocates nothing).
    fn connected_group(&self, roles: &mut Vec<Role>) {
        roles.clear();
        roles.push(self.stage.role());
        for port in &self.outputs {
            let spec = port.service().spec();
            let mut on_demand = spec
                .subscribers
                .iter()
                .filter(|s| s.flow == Flow::OnDemand)
                .peekable();
            if on_demand.peek().is_some() && port.subscribers() > 0 {
                for s in on_demand {
                    if !roles.contains(&s.role) {
                        roles.push(s.role);
                    }
                }
            }
        }
    }

    /// Hands `message` to the stage and sends what it answers.
    fn hand(&mut self, message: &Message) -> Result<()> {
        let was_awaiting = self.stage.awaiting();
        self.stage.on_message(message, &mut self.out);
        let awaiting = self.stage.awaiting();
        match was_awaiting {
            // A new chain: what it sends follows from this message.
            None => self.carried = message.stamps().copied().unwrap_or_default(),
            // The answer it awaited (not a stale one it ignored) joins it.
            Some(s) if s == message.service() && awaiting.is_none() => {
                if let Some(stamps) = message.stamps() {
                    self.carried.fill_from(stamps);
                }
            }
            Some(_) => {}
        }
        let starts_wait = was_awaiting.is_none() && awaiting.is_some();
        if starts_wait {
            self.deadline_ns = monotonic_ns() + self.reply_deadline_ns;
        }
        self.send_out(starts_wait)
    }

    /// Publishes what the stage sent, each stamped; `with_deadline`: the
    /// messages of the call that started a wait carry its deadline.
    fn send_out(&mut self, with_deadline: bool) -> Result<()> {
        let deadline = with_deadline.then_some(self.deadline_ns);
        for mut message in self.out.drain() {
            message.stamp_sent(&self.carried, monotonic_ns());
            if let Some(d) = deadline {
                message.set_deadline(d);
            }
            if let Some(stamps) = message.stamps() {
                self.carried = *stamps;
            }
            let service = message.service();
            let port = self
                .outputs
                .iter()
                .find(|p| p.service() == service)
                .expect("Outgoing::send checks the role publishes it");
            port.send(&message)?;
        }
        Ok(())
    }

    /// Waits for what the stage awaits on `input` until the deadline,
    /// handing it every message that comes there; past the deadline, its
    /// [`Stage::on_deadline`].
    fn await_answer(
        &mut self,
        input: &Input,
        set: &ServiceWaitSet,
        spin: Duration,
        answers: &mut Vec<Message>,
    ) -> Result<()> {
        let role = self.stage.role();
        loop {
            input.port.drain_events();
            input.port.receive_all(answers)?;
            for message in answers.drain(..) {
                self.hand(&message)?;
            }
            if self.stage.awaiting().is_none() {
                return Ok(());
            }
            let now = monotonic_ns();
            let timely = now < self.deadline_ns
                && wait_spinning(
                    set,
                    Some(Duration::from_nanos(self.deadline_ns - now)),
                    spin,
                    || input.port.has_pending(),
                )?;
            if !timely && !input.port.has_pending() {
                self.stage.on_deadline(&mut self.out);
                self.send_out(false)?;
                if let Some(still) = self.stage.awaiting() {
                    bail!("{role} still awaits {still} after its deadline");
                }
                return Ok(());
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use std::cell::RefCell;
    use std::rc::Rc;

    use shared_types::graph::Topic;
    use shared_types::{
        AssistReply, AssistRequest, Command, HumanAction, OperatorInput, Stage as Hop,
    };
    use teleop_runtime::ipc::SendError;

    use super::*;

    /// An outbox that keeps what it is sent, and says how many subscribers
    /// it has.
    struct Recording {
        service: ServiceId,
        sent: Rc<RefCell<Vec<Message>>>,
        subscribers: usize,
    }
    impl AnyOutbox for Recording {
        fn service(&self) -> ServiceId {
            self.service
        }
        fn send(&self, message: &Message) -> Result<(), SendError> {
            assert_eq!(message.service(), self.service);
            self.sent.borrow_mut().push(message.clone());
            Ok(())
        }
        fn subscribers(&self) -> usize {
            self.subscribers
        }
    }

    /// ik-blend in miniature: each input makes a human action and, with an
    /// assist in the group, a request whose reply makes the command.
    #[derive(Default)]
    struct Blend {
        agent: bool,
        waiting: Option<u64>,
    }
    impl Stage for Blend {
        fn role(&self) -> Role {
            Role::IkBlend
        }
        fn on_group(&mut self, roles: &[Role]) {
            self.agent = roles.contains(&Role::Assist);
        }
        fn on_message(&mut self, message: &Message, out: &mut Outgoing) {
            match message {
                Message::OperatorInput(i) => {
                    out.send(HumanAction {
                        tick: i.tick,
                        stamps: i.stamps,
                        ..HumanAction::default()
                    });
                    if self.agent {
                        self.waiting = Some(i.tick);
                        out.send(AssistRequest {
                            tick: i.tick,
                            stamps: i.stamps,
                            ..AssistRequest::default()
                        });
                    } else {
                        out.send(command(i.tick, i.stamps));
                    }
                }
                Message::AssistReply(r) if self.waiting == Some(r.tick) => {
                    self.waiting = None;
                    out.send(command(r.tick, StageStamps::default()));
                }
                _ => {}
            }
        }
        fn awaiting(&self) -> Option<ServiceId> {
            self.waiting.map(|_| ServiceId::AssistReply)
        }
        fn on_deadline(&mut self, out: &mut Outgoing) {
            if let Some(tick) = self.waiting.take() {
                out.send(command(tick, StageStamps::default()));
            }
        }
    }

    fn command(tick: u64, stamps: StageStamps) -> Command {
        Command {
            tick,
            stamps,
            ..Command::default()
        }
    }

    /// The blend driven with recording outboxes for everything ik-blend
    /// publishes, `assist_subscribers` on the requests.
    fn driven(
        stage: &mut Blend,
        assist_subscribers: usize,
    ) -> (Driven<'_>, Rc<RefCell<Vec<Message>>>) {
        let sent = Rc::new(RefCell::new(Vec::new()));
        let outputs = ServiceId::ALL
            .into_iter()
            .filter(|id| id.spec().published_by(Role::IkBlend))
            .map(|service| {
                Box::new(Recording {
                    service,
                    sent: Rc::clone(&sent),
                    subscribers: if service == ServiceId::AssistRequest {
                        assist_subscribers
                    } else {
                        1
                    },
                }) as Box<dyn AnyOutbox>
            })
            .collect();
        let d = Driven {
            stage,
            outputs,
            out: Outgoing::new(Role::IkBlend),
            carried: StageStamps::default(),
            deadline_ns: 0,
            reply_deadline_ns: 5_000_000,
        };
        (d, sent)
    }

    fn input(tick: u64) -> Message {
        let mut stamps = StageStamps::default();
        stamps.mark(Hop::Tick, 1);
        stamps.mark(Hop::Observation, 2);
        stamps.mark(Hop::OperatorInput, 3);
        OperatorInput {
            tick,
            stamps,
            ..OperatorInput::default()
        }
        .into_message()
    }

    fn reply(tick: u64, at: u64) -> Message {
        let mut stamps = StageStamps::default();
        stamps.mark(Hop::AssistReply, at);
        AssistReply {
            tick,
            stamps,
            ..AssistReply::default()
        }
        .into_message()
    }

    #[test]
    fn the_group_has_the_assist_only_while_it_takes_the_requests() {
        let mut stage = Blend::default();
        let mut roles = Vec::new();
        driven(&mut stage, 0).0.connected_group(&mut roles);
        assert_eq!(roles, [Role::IkBlend]);
        driven(&mut stage, 1).0.connected_group(&mut roles);
        assert!(roles.contains(&Role::Assist), "{roles:?}");
    }

    #[test]
    fn a_command_carries_every_hop_of_its_tick_and_the_request_its_deadline() {
        let mut stage = Blend {
            agent: true,
            ..Blend::default()
        };
        let (mut d, sent) = driven(&mut stage, 1);
        let before = monotonic_ns();
        d.hand(&input(7)).expect("sent");
        // A reply for another tick is ignored and joins nothing.
        d.hand(&reply(6, u64::MAX)).expect("sent");
        assert_eq!(d.stage.awaiting(), Some(ServiceId::AssistReply));
        d.hand(&reply(7, before + 1)).expect("sent");
        assert_eq!(d.stage.awaiting(), None);

        let sent = sent.borrow();
        let services: Vec<_> = sent.iter().map(Message::service).collect();
        assert_eq!(
            services,
            [
                ServiceId::HumanAction,
                ServiceId::AssistRequest,
                ServiceId::Command
            ]
        );
        let Message::AssistRequest(request) = &sent[1] else {
            unreachable!()
        };
        assert!(request.deadline_ns >= before + 5_000_000, "{request:?}");
        let human = sent[0].stamps().expect("stamped");
        assert!(human.get(Hop::HumanAction).is_some_and(|t| t >= before));
        assert_eq!(
            request.stamps.get(Hop::HumanAction),
            human.get(Hop::HumanAction),
            "the request carries the human action's hop"
        );
        let c = sent[2].stamps().expect("stamped");
        assert_eq!(c.get(Hop::Tick), Some(1));
        assert_eq!(c.get(Hop::OperatorInput), Some(3));
        assert_eq!(
            c.get(Hop::AssistRequest),
            request.stamps.get(Hop::AssistRequest)
        );
        assert_eq!(
            c.get(Hop::AssistReply),
            Some(before + 1),
            "the awaited reply's, not the stale one's"
        );
        assert!(c.get(Hop::Command).is_some_and(|t| t >= before));
    }

    #[test]
    fn without_an_assist_the_input_is_commanded_at_once_with_no_deadline() {
        let mut stage = Blend::default();
        let (mut d, sent) = driven(&mut stage, 0);
        let mut roles = Vec::new();
        d.connected_group(&mut roles);
        d.stage.on_group(&roles);
        d.hand(&input(3)).expect("sent");
        assert_eq!(d.stage.awaiting(), None);
        let sent = sent.borrow();
        assert_eq!(sent.len(), 2);
        let c = sent[1].stamps().expect("stamped");
        assert!(c.get(Hop::HumanAction).is_some() && c.get(Hop::AssistRequest).is_none());
    }
}
