//! The measured figure: command -> state round trip, driver -> emulator ->
//! driver on loopback, at 1 kHz (one physics step per period), without
//! and with the profile's default latency. Run with `--nocapture` to see
//! the numbers; only sanity is asserted (the machines are shared).

mod common;

use std::time::Duration;

use common::{emulator, emulator_config, robot};
use teleop_driver::Robot;
use teleop_hardware::EmulatorSettings;

const PERIOD: f64 = 0.001;
const CYCLES: usize = 2000;

fn measure(latency: Duration, jitter: Duration) -> (Duration, Duration, Duration, u64) {
    let mut config = emulator_config(PERIOD);
    config.latency = latency;
    config.jitter = jitter;
    config.watchdog_cycles = 1000;
    let emu = emulator(config);
    let mut robot = robot(emu.addr(), PERIOD, Duration::from_millis(50));
    robot.reset(1);
    // Warm-up: caches, the delay thread, the first allocations.
    for _ in 0..100 {
        robot.step();
    }
    robot.link_mut().clear_rtt();
    for _ in 0..CYCLES {
        robot.apply(&[0.0; 8]);
        robot.step();
    }
    let link = robot.link();
    let out = (
        link.rtt_quantile(0.5),
        link.rtt_quantile(0.99),
        link.rtt_quantile(1.0),
        link.watchdog_misses,
    );
    emu.stop().expect("report");
    out
}

#[test]
fn round_trip_latency_on_loopback() {
    let defaults = EmulatorSettings::default();
    let cases = [
        ("latency 0", Duration::ZERO, Duration::ZERO),
        (
            "default latency",
            Duration::from_secs_f64(defaults.latency_ms / 1000.0),
            Duration::from_secs_f64(defaults.jitter_ms / 1000.0),
        ),
    ];
    for (name, latency, jitter) in cases {
        let (p50, p99, max, misses) = measure(latency, jitter);
        println!(
            "round trip, {name} ({:?} + up to {:?} jitter), {CYCLES} cycles at 1 kHz: p50 {:.1} us, p99 {:.1} us, max {:.1} us, misses {misses}",
            latency,
            jitter,
            p50.as_secs_f64() * 1e6,
            p99.as_secs_f64() * 1e6,
            max.as_secs_f64() * 1e6,
        );
        assert!(
            p50 >= latency,
            "{name}: p50 {p50:?} below the configured latency"
        );
        assert!(
            p50 < latency + Duration::from_millis(20),
            "{name}: p50 {p50:?}"
        );
    }
}
