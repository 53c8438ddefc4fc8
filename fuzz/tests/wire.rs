//! The UDP wire at both ends: every datagram, plain or authenticated, is
//! either decoded into values inside the documented bounds or refused with
//! a counted reason; and the emulated controller, fed mutated commands over
//! a real socket, counts every datagram it does not execute and never moves
//! its arm outside the joint limits.

use std::net::UdpSocket;
use std::time::Duration;

use proptest::prelude::*;
use teleop_emulator::EmulatorThread;
use teleop_fuzz::{Tally, bytes_near, runner};
use teleop_hardware::auth::MAX_DATAGRAM;
use teleop_hardware::wire::{
    self, FLAG_RESET, FLAG_SETPOINT, Header, JointCommand, JointState, MAX_GRIPPER_DELTA,
    MAX_JOINT_DELTA, Packet,
};
use teleop_hardware::{EmulatorConfig, Framing, LinkKey};
use teleop_kinematics::panda::{DOF, Q_MAX, Q_MIN};

fn command(session: u32, seq: u64, flags: u32, action: [f32; 8]) -> JointCommand {
    JointCommand {
        header: Header {
            session,
            flags,
            seq,
            send_time_ns: 1,
        },
        episode_seed: 9,
        action,
    }
}

fn sealed(framing: &Framing, plain: &[u8]) -> Vec<u8> {
    let mut out = [0u8; MAX_DATAGRAM];
    framing.seal(plain, &mut out).to_vec()
}

/// What a receiver with `framing` makes of `bytes`: the checks of both
/// ends (open, then decode). True when refused.
fn receive(framing: &Framing, mut bytes: Vec<u8>, tally: &Tally) -> bool {
    let packet = match framing.open(&mut bytes) {
        Err(_) => return true,
        Ok(plain) => match wire::decode(plain) {
            Err(_) => return true,
            Ok(p) => p,
        },
    };
    let in_bounds = match packet {
        Packet::Command(c) => {
            c.action[..DOF]
                .iter()
                .all(|d| d.is_finite() && d.abs() <= MAX_JOINT_DELTA)
                && c.action[DOF].is_finite()
                && c.action[DOF].abs() <= MAX_GRIPPER_DELTA
        }
        Packet::State(s) => {
            s.q.iter()
                .chain(&s.qd)
                .chain(&s.tcp_position)
                .chain(&s.tcp_orientation)
                .chain(&s.flange_position)
                .chain(&s.observation)
                .all(|v| v.is_finite())
                && s.gripper_width.is_finite()
        }
    };
    if !in_bounds {
        tally.reached_motor.set(tally.reached_motor.get() + 1);
    }
    false
}

#[test]
fn the_decoder_at_both_ends_takes_only_values_in_bounds() {
    let key = LinkKey::from_bytes(&[0x42; 32]);
    for (name, framing) in [
        ("wire/plain", Framing::plain()),
        ("wire/authenticated", Framing::authenticated(key)),
    ] {
        let valid_command = sealed(
            &framing,
            &command(
                3,
                5,
                FLAG_SETPOINT,
                [0.01, -0.02, 0.0, 0.1, 0.0, 0.0, 0.3, 0.01],
            )
            .encode(),
        );
        let valid_state = sealed(&framing, &JointState::default().encode());
        let inputs = prop_oneof![bytes_near(valid_command, 120), bytes_near(valid_state, 400),];
        let tally = Tally::default();
        runner()
            .run(&inputs, |bytes| {
                let refused = receive(&framing, bytes, &tally);
                tally.record(refused);
                prop_assert_eq!(tally.reached_motor.get(), 0);
                Ok(())
            })
            .expect("no input breaks the decoder");
        tally.report(name);
        assert!(tally.rejected.get() > 0 && tally.rejected.get() < tally.tried.get());
    }
}

/// The next state the emulator sends, if one comes within a second.
fn next_state(socket: &UdpSocket) -> Option<JointState> {
    let mut buf = [0u8; 1024];
    loop {
        let (n, _) = socket.recv_from(&mut buf).ok()?;
        if let Ok(Packet::State(s)) = wire::decode(&buf[..n]) {
            return Some(s);
        }
    }
}

#[test]
fn the_emulated_controller_counts_what_it_refuses_and_stays_in_its_limits() {
    const PERIOD: f64 = 0.001;
    let emulator = EmulatorThread::spawn(EmulatorConfig {
        watchdog_cycles: 1_000_000,
        ..EmulatorConfig::loopback(PERIOD)
    })
    .expect("emulator");
    let to = emulator.addr();
    let socket = UdpSocket::bind("127.0.0.1:0").expect("bind");
    socket
        .set_read_timeout(Some(Duration::from_secs(1)))
        .expect("timeout");

    // The session and the highest sequence number the emulator may have
    // taken (a mutated datagram can carry any).
    let session = 1u32;
    let high = 1u64;
    let mut sent = 0u64;
    socket
        .send_to(&command(session, 1, FLAG_RESET, [0.0; 8]).encode(), to)
        .expect("send");
    sent += 1;
    next_state(&socket).expect("the reset is answered");
    let arm_in_limits = |s: &JointState| {
        s.q.iter()
            .zip(Q_MIN.iter().zip(&Q_MAX))
            .all(|(q, (lo, hi))| {
                q.is_finite() && f64::from(*q) >= lo - 0.02 && f64::from(*q) <= hi + 0.02
            })
    };

    let action = teleop_fuzz::action_values();
    let inputs = (
        action,
        proptest::collection::vec(any::<(usize, u8)>(), 0..4),
    );
    let tally = Tally::default();
    let state = std::cell::RefCell::new((session, high, sent));
    runner()
        .run(&inputs, |(action, edits)| {
            let mut guard = state.borrow_mut();
            let (session, high, sent) = &mut *guard;
            // A motion command of the session, then header or body bytes
            // changed at random.
            *high += 1;
            let mut bytes = command(*session, *high, FLAG_SETPOINT, action)
                .encode()
                .to_vec();
            for (at, value) in &edits {
                let i = at % bytes.len();
                bytes[i] = *value;
            }
            if bytes.len() >= 24 {
                let seq = u64::from_le_bytes(bytes[16..24].try_into().expect("8 bytes"));
                *high = (*high).max(seq);
            }
            socket.send_to(&bytes, to).expect("send");
            *sent += 1;
            tally.record(false);
            // Every 32 inputs: a valid probe, whose answer shows the
            // emulator has caught up and where the arm is. A mutated
            // datagram may have become a RESET of another session (a
            // takeover) or carried the largest sequence: then a new
            // session starts and its probe must be answered.
            if tally.tried.get() % 32 == 0 {
                let mut answered = false;
                for attempt in 0..2 {
                    if attempt == 1 || *high >= u64::MAX - 1 {
                        *session += 1_000;
                        *high = 1;
                        let c = command(*session, 1, FLAG_RESET, [0.0; 8]);
                        socket.send_to(&c.encode(), to).expect("send");
                        *sent += 1;
                    }
                    *high += 1;
                    let probe = command(*session, *high, 0, [0.0; 8]);
                    socket.send_to(&probe.encode(), to).expect("send");
                    *sent += 1;
                    while let Some(s) = next_state(&socket) {
                        if !arm_in_limits(&s) {
                            tally.reached_motor.set(tally.reached_motor.get() + 1);
                        }
                        if s.header.session == *session && s.command_seq == *high {
                            answered = true;
                            break;
                        }
                    }
                    if answered {
                        break;
                    }
                }
                prop_assert!(answered, "the probe is answered");
                prop_assert_eq!(tally.reached_motor.get(), 0);
            }
            Ok(())
        })
        .expect("the emulator survives every input");
    let (mut session, _, mut sent) = state.into_inner();
    // A last probe: everything sent before it has been taken in.
    session += 1_000;
    for (seq, flags) in [(1, FLAG_RESET), (2, 0)] {
        socket
            .send_to(&command(session, seq, flags, [0.0; 8]).encode(), to)
            .expect("send");
        sent += 1;
    }
    while let Some(s) = next_state(&socket) {
        if s.header.session == session && s.command_seq == 2 {
            break;
        }
    }
    let report = emulator.stop().expect("report");
    // Each datagram was executed or counted as dropped.
    assert_eq!(
        report.stats.commands + report.counters.total(),
        sent,
        "{report}"
    );
    tally.rejected.set(report.counters.total());
    tally.report("wire/emulator over UDP");
    assert!(report.counters.total() > 0, "{report}");
}
