//! The authenticated link: with a shared key, datagrams forged by anyone
//! without it (from the controller's own address, with a huge sequence
//! number: the attack that blocked the plain link) and replays of genuine
//! ones are dropped and counted, and the link goes on.

mod common;

use std::net::UdpSocket;
use std::time::Duration;

use common::{emulator, emulator_config, sim_state};
use teleop_driver::{Robot, StepStatus};
use teleop_hardware::auth::MAX_DATAGRAM;
use teleop_hardware::wire::{self, FLAG_RESET, Header, JointCommand, Packet};
use teleop_hardware::{Framing, LinkKey, UdpRobot, UdpRobotConfig};

const PERIOD: f64 = 0.1;

fn key() -> LinkKey {
    LinkKey::from_bytes(&[0x5a; 32])
}

fn sealed(framing: &Framing, plain: &[u8]) -> Vec<u8> {
    let mut out = [0u8; MAX_DATAGRAM];
    framing.seal(plain, &mut out).to_vec()
}

#[test]
fn forged_states_cannot_block_an_authenticated_driver() {
    let framing = Framing::authenticated(key());
    let ctl = UdpSocket::bind("127.0.0.1:0").expect("bind");
    ctl.set_read_timeout(Some(Duration::from_secs(2)))
        .expect("timeout");
    let mut robot = UdpRobot::new(UdpRobotConfig {
        state_timeout: Duration::from_millis(100),
        key: Some(key()),
        ..UdpRobotConfig::loopback(ctl.local_addr().expect("addr"), PERIOD)
    })
    .expect("driver");
    let to = robot.local_addr();
    let session = robot.session();

    // The forgeries come first, from the controller's own address: a plain
    // state, and states sealed under another key, with a huge sequence.
    let forged = sim_state(session, u64::MAX - 1, 1, 8);
    let other = Framing::authenticated(LinkKey::from_bytes(&[1; 32]));
    ctl.send_to(&forged.encode(), to).expect("send");
    ctl.send_to(&sealed(&other, &forged.encode()), to)
        .expect("send");
    // Then the genuine acknowledgement of the reset (command 1).
    let ack = sim_state(session, 1, 1, 8);
    ctl.send_to(&sealed(&framing, &ack.encode()), to)
        .expect("send");
    robot.reset(8);
    assert_eq!(robot.last_state(), Some(&ack), "the genuine state is taken");
    assert!(robot.ready());

    // The driver's commands carry a valid tag.
    let mut buf = [0u8; MAX_DATAGRAM];
    let (n, _) = ctl.recv_from(&mut buf).expect("the reset command");
    let plain = framing.open(&mut buf[..n]).expect("tagged");
    match wire::decode(plain) {
        Ok(Packet::Command(c)) => assert_eq!(c.header.flags, FLAG_RESET),
        other => panic!("not a command: {other:?}"),
    }

    // A replay of the genuine state is refused by the sequence check; the
    // next genuine one goes through.
    ctl.send_to(&sealed(&framing, &ack.encode()), to)
        .expect("send");
    let next = sim_state(session, 2, 2, 8);
    ctl.send_to(&sealed(&framing, &next.encode()), to)
        .expect("send");
    assert_eq!(robot.step(), StepStatus::Running);
    assert_eq!(robot.last_state(), Some(&next));
    let counters = robot.counters();
    assert_eq!((counters.auth, counters.sequence), (2, 1), "{counters}");
    assert_eq!(counters.total(), 3, "{counters}");
}

#[test]
fn the_emulator_refuses_plain_and_replayed_commands_under_a_key() {
    let mut config = emulator_config(PERIOD);
    config.key = Some(key());
    let emu = emulator(config);
    let framing = Framing::authenticated(key());
    let driver = |key: Option<LinkKey>| {
        UdpRobot::new(UdpRobotConfig {
            state_timeout: Duration::from_millis(500),
            key,
            ..UdpRobotConfig::loopback(emu.addr(), PERIOD)
        })
        .expect("driver")
    };

    // A driver without the key gets no answer: its reset is dropped.
    let mut plain = driver(None);
    plain.reset(3);
    assert!(!plain.ready(), "a plain driver is not served");

    // A driver with the key runs; a second one takes over from it.
    let mut first = driver(Some(key()));
    first.reset(3);
    assert!(first.ready());
    assert_eq!(first.step(), StepStatus::Running);
    let mut second = driver(Some(key()));
    second.reset(4);
    assert!(second.ready());

    // A genuine-looking reset of the replaced session (as a replay of the
    // first driver's would be) cannot take the controller back.
    let intruder = UdpSocket::bind("127.0.0.1:0").expect("bind");
    let replay = JointCommand {
        header: Header {
            session: first.session(),
            flags: FLAG_RESET,
            seq: 1_000,
            send_time_ns: 1,
        },
        episode_seed: 5,
        action: [0.0; 8],
    };
    intruder
        .send_to(&sealed(&framing, &replay.encode()), emu.addr())
        .expect("send");
    std::thread::sleep(Duration::from_millis(50));
    for _ in 0..3 {
        assert_eq!(second.step(), StepStatus::Running);
    }
    assert_eq!(second.counters().total(), 0, "{}", second.counters());
    assert_eq!(second.link().watchdog_misses, 0);
    assert_eq!(second.last_state().map(|s| s.episode_seed), Some(4));

    drop((plain, first, second));
    let report = emu.stop().expect("report");
    assert!(report.counters.auth >= 1, "{report}");
    assert!(report.counters.sequence >= 1, "{report}");
}
