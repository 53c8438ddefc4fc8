//! The generic process runner: one [`Stage`] in its own process. Its ports
//! come from the graph (every service the graph subscribes its role to and
//! lets it publish), the subscriptions that wake it go on its WaitSet, and
//! each wake-up hands the stage what came: the messages that do not wake it
//! first (the tick's observation is there when its input comes), then those
//! that answer an earlier tick ([`Flow::Later`]: the driver takes the last
//! tick's command before the next tick), then those of this tick. What the
//! stage sends is stamped with its hop and the stamps of what led to it, and
//! published; a stage that awaits an answer gets it, or its deadline, before
//! the next message. Outputs with history (the episode events a restarted
//! recorder must get) hand it to a new subscriber at the next tick even when
//! nothing is sent on them.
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

/// One input port, whether its messages wake the stage and whether they
/// start a tick's chain (the message the wait paces itself on).
struct Input {
    port: Box<dyn AnyInbox>,
    wakes: bool,
    paces: bool,
}

/// One output port and whether a subscriber takes its history, and if so
/// whether it was sent on since the last paced wake-up (which delivers the
/// history of those that were not).
struct Output {
    port: Box<dyn AnyOutbox>,
    history: bool,
    sent: bool,
}

impl Output {
    /// `port`, taking history when a subscriber of its service does.
    fn new(port: Box<dyn AnyOutbox>) -> Self {
        let history = port
            .service()
            .spec()
            .subscribers
            .iter()
            .any(|s| s.history > 0);
        Self {
            port,
            history,
            sent: false,
        }
    }
}

/// The stage with its outputs, and the stamps of the message chain it is
/// in (the message it was handed and what it sent since).
struct Driven<'a> {
    stage: &'a mut dyn Stage,
    outputs: Vec<Output>,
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
    for InputSpec {
        service,
        wakes,
        paces,
    } in input_order(role, |id| stage.takes(id))
    {
        let port = ctx
            .subscribe_any(service, role)
            .with_context(|| format!("{role} subscribing to {service}"))?;
        inputs.push(Input { port, wakes, paces });
    }
    let mut outputs = Vec::new();
    for id in ServiceId::ALL {
        if id.spec().published_by(role) {
            let port = ctx
                .publish_any(id, role)
                .with_context(|| format!("{role} publishing {id}"))?;
            outputs.push(Output::new(port));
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
    driven.stage.on_start(&mut driven.out);
    driven.send_out(false)?;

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
        for input in &inputs {
            input.port.drain_events();
        }
        // What came while the stage worked (the tick that a lockstep clock
        // sent on the receipt, during the driver's physics) is handed in
        // the same wake-up; its wake-up event only makes the next wait
        // return at once.
        loop {
            let mut paced = false;
            for input in &inputs {
                let n = input.port.receive_all(&mut batch)?;
                paced |= input.paces && n > 0;
            }
            if batch.is_empty() {
                break;
            }
            if paced {
                spinner.paced();
                driven.deliver_history()?;
            }
            let now = monotonic_ns();
            for mut message in batch.drain(..) {
                message.stamp_received(now);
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
    }
    driven.stage.on_stop();
    Ok(())
}

/// An input as the graph declares it for a role.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct InputSpec {
    service: ServiceId,
    wakes: bool,
    paces: bool,
}

/// The services the graph subscribes `role` to (those it `takes`), in the
/// order a wake-up hands them: context, then what answers the last tick,
/// then what starts this one (the graph's order within each).
fn input_order(role: Role, takes: impl Fn(ServiceId) -> bool) -> Vec<InputSpec> {
    let mut inputs: Vec<InputSpec> = ServiceId::ALL
        .into_iter()
        .filter(|&id| takes(id))
        .filter_map(|service| {
            let sub = service.spec().subscription(role)?;
            Some(InputSpec {
                service,
                wakes: sub.wakes,
                paces: sub.wakes && sub.flow != Flow::Later,
            })
        })
        .collect();
    // A stable sort keeps the graph's order.
    inputs.sort_by_key(|i| (i.wakes, i.paces));
    inputs
}

impl Driven<'_> {
    /// Its role and the roles that take what it sends only on demand and
    /// are connected now (ik-blend asks the assist only while one is),
    /// into `roles` (kept, so a wake-up allocates nothing).
    fn connected_group(&self, roles: &mut Vec<Role>) {
        roles.clear();
        roles.push(self.stage.role());
        for Output { port, .. } in &self.outputs {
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
        self.send_out(starts_wait)?;
        self.stage.on_sent(&mut self.out);
        self.send_out(false)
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
            let output = self
                .outputs
                .iter_mut()
                .find(|o| o.port.service() == service)
                .expect("Outgoing::send checks the role publishes it");
            output.port.send(&message)?;
            output.sent = true;
        }
        Ok(())
    }

    /// Hands their history to new subscribers of the outputs with history
    /// that nothing was sent on since the last call (a send does it).
    fn deliver_history(&mut self) -> Result<()> {
        for output in &mut self.outputs {
            if output.history && !output.sent {
                output.port.deliver_history()?;
            }
            output.sent = false;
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
            let now = monotonic_ns();
            for mut message in answers.drain(..) {
                message.stamp_received(now);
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
        histories: Rc<RefCell<Vec<ServiceId>>>,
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
        fn deliver_history(&self) -> Result<(), SendError> {
            self.histories.borrow_mut().push(self.service);
            Ok(())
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

    /// Recording outboxes for everything `role` publishes (`histories`
    /// says which were asked to deliver their history),
    /// `assist_subscribers` on the requests.
    fn outputs(
        role: Role,
        sent: &Rc<RefCell<Vec<Message>>>,
        histories: &Rc<RefCell<Vec<ServiceId>>>,
        assist_subscribers: usize,
    ) -> Vec<Output> {
        ServiceId::ALL
            .into_iter()
            .filter(|id| id.spec().published_by(role))
            .map(|service| {
                Output::new(Box::new(Recording {
                    service,
                    sent: Rc::clone(sent),
                    subscribers: if service == ServiceId::AssistRequest {
                        assist_subscribers
                    } else {
                        1
                    },
                    histories: Rc::clone(histories),
                }))
            })
            .collect()
    }

    /// The blend driven with recording outboxes.
    fn driven(
        stage: &mut Blend,
        assist_subscribers: usize,
    ) -> (Driven<'_>, Rc<RefCell<Vec<Message>>>) {
        let sent = Rc::new(RefCell::new(Vec::new()));
        let histories = Rc::new(RefCell::new(Vec::new()));
        let d = Driven {
            stage,
            outputs: outputs(Role::IkBlend, &sent, &histories, assist_subscribers),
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
    fn the_driver_takes_the_last_ticks_command_before_the_next_tick() {
        let order = input_order(Role::Driver, |_| true);
        let services: Vec<_> = order.iter().map(|i| i.service).collect();
        assert_eq!(
            services,
            [ServiceId::Command, ServiceId::RunControl, ServiceId::Tick]
        );
        let paced: Vec<_> = order
            .iter()
            .filter(|i| i.paces)
            .map(|i| i.service)
            .collect();
        assert_eq!(
            paced,
            [ServiceId::Tick],
            "the tick, not the command, paces the wait"
        );
        // ik-blend: the observation and gamma before the input and reply.
        let services: Vec<_> = input_order(Role::IkBlend, |_| true)
            .iter()
            .map(|i| i.service)
            .collect();
        assert_eq!(
            services,
            [
                ServiceId::Observation,
                ServiceId::Control,
                ServiceId::OperatorInput,
                ServiceId::AssistReply
            ]
        );
        // What a stage does not take is not opened.
        let operator = input_order(Role::Operator, |id| id != ServiceId::DeviceInput);
        assert!(operator.iter().all(|i| i.service != ServiceId::DeviceInput));
    }

    /// The driver in miniature: each tick an observation, each command a
    /// receipt; `sent` is the recording its outboxes share, read by
    /// `on_sent` into `sent_before_step` (what was out when it stepped).
    #[derive(Default)]
    struct Observer {
        sent: Rc<RefCell<Vec<Message>>>,
        sent_before_step: Vec<usize>,
    }
    impl Stage for Observer {
        fn role(&self) -> Role {
            Role::Driver
        }
        fn on_message(&mut self, message: &Message, out: &mut Outgoing) {
            match message {
                Message::Tick(t) => out.send(shared_types::Observation {
                    tick: t.tick,
                    ..shared_types::Observation::default()
                }),
                Message::Command(c) => out.send(shared_types::CommandReceipt {
                    tick: c.tick,
                    ..shared_types::CommandReceipt::default()
                }),
                _ => {}
            }
        }
        fn on_sent(&mut self, _out: &mut Outgoing) {
            self.sent_before_step.push(self.sent.borrow().len());
        }
    }

    /// `stage` driven with recording outboxes (those its `sent` shares).
    fn driven_observer<'a>(
        stage: &'a mut Observer,
        histories: &Rc<RefCell<Vec<ServiceId>>>,
    ) -> Driven<'a> {
        let outputs = outputs(Role::Driver, &stage.sent, histories, 0);
        Driven {
            outputs,
            stage,
            out: Outgoing::new(Role::Driver),
            carried: StageStamps::default(),
            deadline_ns: 0,
            reply_deadline_ns: 0,
        }
    }

    #[test]
    fn a_stage_works_on_after_its_answer_is_out() {
        let (mut stage, histories) = (Observer::default(), Rc::default());
        let mut d = driven_observer(&mut stage, &histories);
        d.hand(&Command::default().into_message()).expect("sent");
        assert_eq!(
            stage.sent_before_step,
            [1],
            "the receipt was published before the stage stepped"
        );
    }

    #[test]
    fn outputs_with_history_deliver_it_at_a_tick_unless_they_were_sent_on() {
        let (mut stage, histories) = (Observer::default(), Rc::default());
        let sent = Rc::clone(&stage.sent);
        let mut d = driven_observer(&mut stage, &histories);
        // Before anything was sent: every output a subscriber takes the
        // history of (the recorder's observations and episode events, the
        // console's scene).
        d.deliver_history().expect("delivered");
        assert_eq!(
            *histories.borrow(),
            [
                ServiceId::Observation,
                ServiceId::EpisodeEvent,
                ServiceId::SceneShapes
            ]
        );
        histories.borrow_mut().clear();
        d.hand(&shared_types::Tick::default().into_message())
            .expect("sent");
        d.deliver_history().expect("delivered");
        assert_eq!(
            *histories.borrow(),
            [ServiceId::EpisodeEvent, ServiceId::SceneShapes],
            "the observation's send delivered its history"
        );
        assert_eq!(sent.borrow().len(), 1);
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
