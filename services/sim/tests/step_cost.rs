//! Prints the wall time of one control tick at 10, 20 and 100 Hz (run with
//! `--nocapture`); nothing is asserted about time.

mod common;

use common::{Scripted, Variant};
use std::time::Instant;
use teleop_sim::{PickPlace, SimConfig};

#[test]
fn report_step_cost() {
    for period in [0.1, 0.05, 0.01] {
        let cfg = SimConfig {
            control_period: period,
            ..Default::default()
        };
        let mut sim = PickPlace::new(cfg).unwrap();
        sim.reset(0);
        let mut ctl = Scripted::new(&sim, Variant::Normal);
        let ticks = (8.0 / period) as usize;
        let mut times = Vec::with_capacity(ticks);
        for _ in 0..ticks {
            let a = ctl.action(&sim);
            let t0 = Instant::now();
            sim.apply_action(&a);
            sim.step();
            let _ = sim.observation();
            times.push(t0.elapsed().as_secs_f64() * 1e6);
        }
        times.sort_by(f64::total_cmp);
        let mean = times.iter().sum::<f64>() / times.len() as f64;
        let p = |q: f64| times[((times.len() - 1) as f64 * q) as usize];
        println!(
            "control {:>3.0} Hz ({} physics steps/tick): tick mean {:.0} us, p50 {:.0} us, p99 {:.0} us, max {:.0} us; per physics step {:.0} us",
            1.0 / period,
            sim.substeps_per_tick(),
            mean,
            p(0.5),
            p(0.99),
            p(1.0),
            mean / sim.substeps_per_tick() as f64
        );
    }
}
