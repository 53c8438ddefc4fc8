//! The generic in-process runner: every stage in one thread, each message
//! delivered to the stages the graph subscribes to its service, in the
//! order it was sent. A lockstep run of the process group delivers the
//! same messages to the same stages, so both give the same episodes.

use std::collections::VecDeque;

use shared_types::graph::{Message, Role};

use crate::stage::{Outgoing, Stage};

/// Tells each of `stages` which roles the group has, then starts each
/// ([`Stage::on_start`]), delivering what it says (call once, before the
/// first [`deliver`]).
pub fn form_group(stages: &mut [&mut dyn Stage]) {
    let roles: Vec<Role> = stages.iter().map(|s| s.role()).collect();
    for stage in stages.iter_mut() {
        stage.on_group(&roles);
    }
    for i in 0..stages.len() {
        let mut out = Outgoing::new(stages[i].role());
        stages[i].on_start(&mut out);
        for message in out.take() {
            deliver(stages, message, |_| {});
        }
    }
}

/// Delivers `first` and everything the stages send because of it, until
/// nothing is left: each message goes to every stage of `stages` that the
/// graph subscribes to its service (in `stages`' order), first in, first
/// out, and `tap` sees each one before its subscribers do (the runner's own
/// bookkeeping, as the launcher's subscriptions). A stage still awaiting a
/// message when the queue runs dry gets its deadline: in one process
/// nothing else can answer.
pub fn deliver(stages: &mut [&mut dyn Stage], first: Message, mut tap: impl FnMut(&Message)) {
    let mut queue = VecDeque::from([first]);
    loop {
        while let Some(message) = queue.pop_front() {
            tap(&message);
            let spec = message.service().spec();
            for stage in stages.iter_mut() {
                let role = stage.role();
                if spec.subscription(role).is_some() {
                    let mut out = Outgoing::new(role);
                    stage.on_message(&message, &mut out);
                    queue.extend(out.take());
                    stage.on_sent(&mut out);
                    queue.extend(out.take());
                }
            }
        }
        let Some(waiting) = stages.iter_mut().find(|s| s.awaiting().is_some()) else {
            return;
        };
        let mut out = Outgoing::new(waiting.role());
        waiting.on_deadline(&mut out);
        queue.extend(out.take());
        if queue.is_empty() && waiting.awaiting().is_some() {
            // A stage that neither finishes nor sends would spin here.
            panic!(
                "{} still awaits {:?} after its deadline",
                waiting.role(),
                waiting.awaiting()
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use shared_types::graph::ServiceId;
    use shared_types::{AssistReply, AssistRequest, Command, Observation, OperatorInput, Tick};

    use super::*;

    /// Answers each tick with an observation; counts the commands.
    struct Driver {
        commands: Vec<u64>,
    }
    impl Stage for Driver {
        fn role(&self) -> Role {
            Role::Driver
        }
        fn on_message(&mut self, message: &Message, out: &mut Outgoing) {
            match message {
                Message::Tick(t) => out.send(Observation {
                    tick: t.tick,
                    ..Observation::default()
                }),
                Message::Command(c) => self.commands.push(c.tick),
                _ => {}
            }
        }
    }

    /// Asks the agent for each input when one is there, and commands on
    /// its reply or, past the deadline, alone.
    struct Blend {
        agent: bool,
        waiting: Option<u64>,
        sources: Vec<&'static str>,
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
                Message::OperatorInput(i) if self.agent => {
                    self.waiting = Some(i.tick);
                    out.send(AssistRequest {
                        tick: i.tick,
                        ..AssistRequest::default()
                    });
                }
                Message::OperatorInput(i) => self.command(i.tick, "alone", out),
                Message::AssistReply(r) if self.waiting == Some(r.tick) => {
                    self.waiting = None;
                    self.command(r.tick, "reply", out);
                }
                _ => {}
            }
        }
        fn awaiting(&self) -> Option<ServiceId> {
            self.waiting.map(|_| ServiceId::AssistReply)
        }
        fn on_deadline(&mut self, out: &mut Outgoing) {
            if let Some(tick) = self.waiting.take() {
                self.command(tick, "deadline", out);
            }
        }
    }
    impl Blend {
        fn command(&mut self, tick: u64, source: &'static str, out: &mut Outgoing) {
            self.sources.push(source);
            out.send(Command {
                tick,
                ..Command::default()
            });
        }
    }

    struct Operator;
    impl Stage for Operator {
        fn role(&self) -> Role {
            Role::Operator
        }
        fn on_message(&mut self, message: &Message, out: &mut Outgoing) {
            if let Message::Observation(o) = message {
                out.send(OperatorInput {
                    tick: o.tick,
                    ..OperatorInput::default()
                });
            }
        }
    }

    /// Replies to every request, or (silent) to none.
    struct Assist {
        silent: bool,
    }
    impl Stage for Assist {
        fn role(&self) -> Role {
            Role::Assist
        }
        fn on_message(&mut self, message: &Message, out: &mut Outgoing) {
            if let Message::AssistRequest(r) = message
                && !self.silent
            {
                out.send(AssistReply {
                    tick: r.tick,
                    ..AssistReply::default()
                });
            }
        }
    }

    fn tick(n: u64) -> Message {
        Tick {
            tick: n,
            ..Tick::default()
        }
        .into()
    }

    fn run(assist: Option<Assist>) -> (Driver, Blend, Vec<ServiceId>) {
        let mut driver = Driver { commands: vec![] };
        let mut blend = Blend {
            agent: false,
            waiting: None,
            sources: vec![],
        };
        let mut operator = Operator;
        let mut assist = assist;
        let mut seen = Vec::new();
        {
            let mut stages: Vec<&mut dyn Stage> = vec![&mut driver, &mut operator, &mut blend];
            if let Some(a) = &mut assist {
                stages.push(a);
            }
            form_group(&mut stages);
            for n in 0..2 {
                deliver(&mut stages, tick(n), |m| seen.push(m.service()));
            }
        }
        (driver, blend, seen)
    }

    #[test]
    fn messages_follow_the_graph_in_the_order_sent() {
        let (driver, blend, seen) = run(Some(Assist { silent: false }));
        use ServiceId::*;
        let one_tick = [
            Tick,
            Observation,
            OperatorInput,
            AssistRequest,
            AssistReply,
            Command,
        ];
        assert_eq!(seen, [one_tick, one_tick].concat());
        // The command reached the driver, the one subscriber in the group.
        assert_eq!(driver.commands, [0, 1]);
        assert_eq!(blend.sources, ["reply", "reply"]);
    }

    #[test]
    fn without_an_assist_the_blend_never_asks() {
        let (driver, blend, seen) = run(None);
        assert!(!seen.contains(&ServiceId::AssistRequest));
        assert_eq!(driver.commands, [0, 1]);
        assert_eq!(blend.sources, ["alone", "alone"]);
    }

    #[test]
    fn a_reply_that_never_comes_meets_the_deadline() {
        let (driver, blend, _) = run(Some(Assist { silent: true }));
        assert_eq!(driver.commands, [0, 1]);
        assert_eq!(blend.sources, ["deadline", "deadline"]);
    }

    #[test]
    #[should_panic(expected = "does not let it publish")]
    fn a_stage_cannot_send_what_its_role_does_not_publish() {
        let mut out = Outgoing::new(Role::Operator);
        out.send(Command::default());
    }
}
