//! What authenticating the robot link costs: sealing and opening one
//! datagram (HMAC-SHA256 over a 72-byte command, a 288-byte state) against
//! the plain copy, and the driver -> emulator -> driver round trip at 1 kHz
//! on loopback, plain and authenticated, in the same run.
//!
//! `cargo bench -p teleop-hardware --bench link`

use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use teleop_driver::Robot;
use teleop_emulator::EmulatorThread;
use teleop_hardware::auth::MAX_DATAGRAM;
use teleop_hardware::wire::{Header, JointCommand, JointState};
use teleop_hardware::{EmulatorConfig, Framing, LinkKey, UdpRobot, UdpRobotConfig};

const PERIOD: f64 = 0.001;

fn command() -> JointCommand {
    JointCommand {
        header: Header {
            session: 1,
            flags: teleop_hardware::wire::FLAG_SETPOINT,
            seq: 42,
            send_time_ns: 1,
        },
        episode_seed: 0,
        action: [0.001; 8],
    }
}

fn framings() -> [(&'static str, Framing); 2] {
    [
        ("plain", Framing::plain()),
        (
            "hmac-sha256",
            Framing::authenticated(LinkKey::from_bytes(&[7; 32])),
        ),
    ]
}

fn seal_and_open(c: &mut Criterion) {
    let mut group = c.benchmark_group("link/seal+open");
    let datagrams = [
        ("command 72 B", command().encode().to_vec()),
        ("state 288 B", JointState::default().encode().to_vec()),
    ];
    for (name, plain) in &datagrams {
        for (framing_name, framing) in framings() {
            let mut out = [0u8; MAX_DATAGRAM];
            group.bench_function(format!("{name}/{framing_name}"), |b| {
                b.iter(|| {
                    let mut sent = [0u8; MAX_DATAGRAM];
                    let datagram = framing.seal(std::hint::black_box(plain), &mut out);
                    let n = datagram.len();
                    sent[..n].copy_from_slice(datagram);
                    framing.open(&mut sent[..n]).map(<[u8]>::len)
                })
            });
        }
    }
    group.finish();
}

fn round_trip(c: &mut Criterion) {
    let mut group = c.benchmark_group("link/round-trip-1kHz");
    group.measurement_time(Duration::from_secs(4));
    for (name, framing) in framings() {
        let key = framing
            .is_authenticated()
            .then(|| LinkKey::from_bytes(&[7; 32]));
        let emulator = EmulatorThread::spawn(EmulatorConfig {
            watchdog_cycles: 10_000,
            key: key.clone(),
            ..EmulatorConfig::loopback(PERIOD)
        })
        .expect("emulator starts");
        let mut robot = UdpRobot::new(UdpRobotConfig {
            state_timeout: Duration::from_millis(50),
            key,
            ..UdpRobotConfig::loopback(emulator.addr(), PERIOD)
        })
        .expect("driver binds");
        robot.reset(1);
        group.bench_function(name, |b| {
            b.iter(|| {
                robot.apply(&[0.0; 8]);
                robot.step()
            })
        });
        assert_eq!(robot.counters().total(), 0, "no datagram dropped");
        drop(robot);
        emulator.stop().expect("emulator report");
    }
    group.finish();
}

criterion_group!(benches, seal_and_open, round_trip);
criterion_main!(benches);
