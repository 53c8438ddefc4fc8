//! Hostile datagrams at both ends: random bytes, a wrong version, NaN,
//! replayed or old sequence numbers, a foreign session, a wrong source.
//! Each is dropped and counted, and none changes what is applied.

mod common;

use std::net::{SocketAddr, UdpSocket};
use std::time::Duration;

use common::{emulator, emulator_config, sim_state};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use teleop_driver::{Robot, StepStatus};
use teleop_hardware::wire::{
    self, FLAG_RESET, FLAG_SETPOINT, Header, JointCommand, JointState, Packet,
};
use teleop_hardware::{Counters, UdpRobot, UdpRobotConfig};
use teleop_sim::SimRobot;

const PERIOD: f64 = 0.1;

fn socket() -> UdpSocket {
    let s = UdpSocket::bind("127.0.0.1:0").expect("bind");
    s.set_read_timeout(Some(Duration::from_secs(2)))
        .expect("timeout");
    s
}

fn random_bytes(rng: &mut ChaCha8Rng, len: usize) -> Vec<u8> {
    (0..len).map(|_| rng.random()).collect()
}

fn received_command(ctl: &UdpSocket) -> JointCommand {
    let mut buf = [0u8; 512];
    let (n, _) = ctl.recv_from(&mut buf).expect("a command");
    match wire::decode(&buf[..n]) {
        Ok(Packet::Command(c)) => c,
        other => panic!("not a command: {other:?}"),
    }
}

#[test]
fn the_driver_drops_and_counts_hostile_states() {
    // The test's socket plays the controller; `intruder` is anyone else.
    let ctl = socket();
    let intruder = socket();
    let config = UdpRobotConfig {
        state_timeout: Duration::from_millis(100),
        ..UdpRobotConfig::loopback(ctl.local_addr().expect("addr"), PERIOD)
    };
    let mut robot = UdpRobot::new(config).expect("driver");
    let to = robot.local_addr();
    let session = robot.session();

    // Reset, acknowledged by a state queued before it is sent (command 1).
    let ack = sim_state(session, 1, 1, 8);
    ctl.send_to(&ack.encode(), to).expect("send");
    robot.reset(8);
    assert_eq!(received_command(&ctl).header.flags, FLAG_RESET);
    assert_eq!(robot.last_state(), Some(&ack));

    let action = [0.01, -0.01, 0.02, -0.02, 0.01, 0.0, 0.0, -0.002];
    assert!(matches!(
        robot.apply(&action),
        teleop_driver::ApplyOutcome::Applied { clamped: false }
    ));

    let mut rng = ChaCha8Rng::seed_from_u64(77);
    let mut moved = sim_state(session, 2, 2, 8);
    moved.q[0] += 0.01;
    let mut forged = moved;
    forged.q[0] = 1.0;
    let hostile: Vec<(&UdpSocket, Vec<u8>)> = vec![
        (&ctl, random_bytes(&mut rng, 10)),  // size
        (&ctl, random_bytes(&mut rng, 288)), // magic
        (&ctl, {
            let mut b = moved.encode();
            b[4] = 9;
            b.to_vec()
        }), // version
        (&ctl, {
            let mut s = moved;
            s.qd[2] = f32::NAN;
            s.encode().to_vec()
        }), // non-finite
        (&ctl, {
            let mut s = moved;
            s.q[1] = 9.0;
            s.encode().to_vec()
        }), // out of range
        (&ctl, ack.encode().to_vec()),       // replayed seq 1
        (&ctl, {
            let mut s = forged;
            s.header.session = session.wrapping_add(1);
            s.encode().to_vec()
        }), // foreign session
        (&ctl, {
            let mut s = forged;
            s.command_seq = 99;
            s.encode().to_vec()
        }), // acknowledges a command never sent
        (&ctl, JointCommand::default().encode().to_vec()), // wrong kind
        (&intruder, forged.encode().to_vec()), // wrong source
    ];
    for (from, bytes) in &hostile {
        from.send_to(bytes, to).expect("send");
    }
    ctl.send_to(&moved.encode(), to).expect("send");
    // Replays of the good state, after it.
    ctl.send_to(&moved.encode(), to).expect("send");
    intruder.send_to(&moved.encode(), to).expect("send");

    assert_eq!(robot.step(), StepStatus::Running);
    let sent = received_command(&ctl);
    assert_eq!(sent.header.flags, FLAG_SETPOINT);
    assert_eq!(
        sent.action, action,
        "the applied setpoint went out unchanged"
    );
    assert_eq!(robot.last_state(), Some(&moved));

    // The next step reads the replays, gets no valid state, holds.
    assert_eq!(robot.step(), StepStatus::Running);
    let held = received_command(&ctl);
    assert_eq!((held.header.seq, held.header.flags), (3, 0));
    assert_eq!(robot.last_state(), Some(&moved));
    let mut obs = shared_types::Observation::default();
    robot.observe(&mut obs);
    assert_eq!(obs.robot.joints(), &moved.q[..]);

    assert_eq!(
        robot.counters(),
        Counters {
            size: 1,
            magic: 1,
            version: 1,
            kind: 1,
            sequence: 4,
            non_finite: 1,
            out_of_range: 1,
            source: 2,
            auth: 0,
        }
    );
    assert_eq!(robot.link().watchdog_misses, 1);
}

fn command(session: u32, seq: u64, flags: u32, seed: u64, action: [f32; 8]) -> Vec<u8> {
    JointCommand {
        header: Header {
            session,
            flags,
            seq,
            send_time_ns: 1,
        },
        episode_seed: seed,
        action,
    }
    .encode()
    .to_vec()
}

fn state_reply(driver: &UdpSocket) -> JointState {
    let mut buf = [0u8; 512];
    let (n, _) = driver.recv_from(&mut buf).expect("a state");
    match wire::decode(&buf[..n]) {
        Ok(Packet::State(s)) => s,
        other => panic!("not a state: {other:?}"),
    }
}

#[test]
fn the_emulator_drops_and_counts_hostile_commands() {
    let emu = emulator(emulator_config(PERIOD));
    let addr: SocketAddr = emu.addr();
    // The test's socket plays the driver.
    let driver = socket();
    let intruder = socket();
    let session = 0x5eed;
    let a = [0.02, 0.01, -0.01, 0.02, 0.0, 0.01, 0.0, -0.003];
    let b = [0.1, -0.1, 0.1, -0.1, 0.1, -0.1, 0.1, 0.004];

    driver
        .send_to(&command(session, 1, FLAG_RESET, 6, [0.0; 8]), addr)
        .expect("send");
    assert_eq!(state_reply(&driver).command_seq, 1);
    driver
        .send_to(&command(session, 2, FLAG_SETPOINT, 0, a), addr)
        .expect("send");
    assert_eq!(state_reply(&driver).command_seq, 2);

    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut nan = b;
    nan[3] = f32::NAN;
    let mut wrong_version = command(session, 3, FLAG_SETPOINT, 0, b);
    wrong_version[4] = 7;
    let hostile: Vec<(&UdpSocket, Vec<u8>)> = vec![
        (&driver, random_bytes(&mut rng, 5)),                  // size
        (&driver, random_bytes(&mut rng, 72)),                 // magic
        (&driver, wrong_version),                              // version
        (&driver, command(session, 3, FLAG_SETPOINT, 0, nan)), // non-finite
        (&driver, command(session, 3, FLAG_SETPOINT, 0, [4.0; 8])), // out of range
        (&driver, command(session, 2, FLAG_SETPOINT, 0, b)),   // replayed seq
        (&driver, command(session + 1, 9, FLAG_SETPOINT, 0, b)), // foreign session
        (&driver, sim_state(session, 1, 1, 6).encode().to_vec()), // wrong kind
        (&intruder, command(session, 10, FLAG_SETPOINT, 0, b)), // wrong source
    ];
    for (from, bytes) in &hostile {
        from.send_to(bytes, addr).expect("send");
    }
    // One more period on the setpoint `a`.
    driver
        .send_to(&command(session, 3, 0, 0, [0.0; 8]), addr)
        .expect("send");
    let after = state_reply(&driver);
    assert_eq!((after.command_seq, after.episode_tick), (3, 2));

    // The same two periods in the simulation: bit for bit.
    let mut sim = SimRobot::new(shared_types::TaskId::GripperPickPlace, PERIOD, 30.0).expect("sim");
    sim.reset(6);
    sim.apply(&a);
    sim.step();
    sim.step();
    assert_eq!(after.q, sim.sim().robot_state().arm_q());
    assert_eq!(after.observation[..], sim.sim().observation()[..]);

    let report = emu.stop().expect("report");
    assert_eq!(
        report.counters,
        Counters {
            size: 1,
            magic: 1,
            version: 1,
            kind: 1,
            sequence: 2,
            non_finite: 1,
            out_of_range: 1,
            source: 1,
            auth: 0,
        },
        "{report}"
    );
    assert_eq!(report.stats.commands, 3);
}
