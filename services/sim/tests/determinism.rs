//! Same seed and actions give bit-identical runs; seeds randomise the cube
//! inside the 10 x 10 cm square.

mod common;

use common::{Scripted, Variant};
use teleop_sim::tasks::pick_place::{CUBE_NOMINAL_START, CUBE_START_HALF_RANGE};
use teleop_sim::{PickPlace, SimConfig, cube_start_for_seed};

fn run(sim: &mut PickPlace, seed: u64, ticks: usize) -> Vec<Vec<u32>> {
    sim.reset(seed);
    let mut ctl = Scripted::new(sim, Variant::Normal);
    let mut out = Vec::with_capacity(ticks);
    for _ in 0..ticks {
        let a = ctl.action(sim);
        sim.apply_action(&a);
        sim.step();
        out.push(sim.observation().into_iter().map(f32::to_bits).collect());
    }
    out
}

#[test]
fn same_seed_same_actions_bit_identical() {
    let cfg = SimConfig::default();
    let mut a = PickPlace::new(cfg).unwrap();
    let mut b = PickPlace::new(cfg).unwrap();
    // 100 ticks at 20 Hz run through the approach, the grasp and the lift.
    let ra = run(&mut a, 42, 100);
    let rb = run(&mut b, 42, 100);
    assert_eq!(ra, rb);
    assert!(a.is_cube_held(), "the run exercised contacts");
    // Printed so that runs in separate processes can be compared by eye.
    let digest = ra.iter().flatten().fold(0xcbf2_9ce4_8422_2325u64, |h, &x| {
        (h ^ u64::from(x)).wrapping_mul(0x100_0000_01b3)
    });
    println!("observation digest after 100 ticks: {digest:016x}");
    assert_eq!(
        a.robot_state().arm_q().map(f32::to_bits),
        b.robot_state().arm_q().map(f32::to_bits)
    );
}

#[test]
fn reset_leaves_no_history() {
    let cfg = SimConfig::default();
    let mut used = PickPlace::new(cfg).unwrap();
    let _ = run(&mut used, 3, 90);
    let mut fresh = PickPlace::new(cfg).unwrap();
    assert_eq!(run(&mut used, 9, 100), run(&mut fresh, 9, 100));
    assert_eq!(used.elapsed_ticks(), 100);
}

#[test]
fn seeds_spread_the_cube_inside_the_square() {
    let mut sim = PickPlace::new(SimConfig::default()).unwrap();
    let mut starts = Vec::new();
    for seed in 0..50u64 {
        sim.reset(seed);
        let c = sim.cube_start();
        assert_eq!(c, cube_start_for_seed(seed));
        assert!((c[0] - CUBE_NOMINAL_START[0]).abs() <= CUBE_START_HALF_RANGE);
        assert!((c[1] - CUBE_NOMINAL_START[1]).abs() <= CUBE_START_HALF_RANGE);
        assert_eq!(c[2], CUBE_NOMINAL_START[2]);
        let p = sim.cube_position();
        assert!((p[0] as f64 - c[0]).abs() < 1e-6 && (p[1] as f64 - c[1]).abs() < 1e-6);
        starts.push(c);
    }
    for i in 0..starts.len() {
        for j in 0..i {
            assert_ne!(starts[i], starts[j], "seeds {i} and {j}");
        }
    }
    // Spread: the starts cover most of the square in both axes.
    let span = |k: usize| {
        let (lo, hi) = starts
            .iter()
            .fold((f64::MAX, f64::MIN), |(l, h), c| (l.min(c[k]), h.max(c[k])));
        hi - lo
    };
    assert!(
        span(0) > 0.07 && span(1) > 0.07,
        "spans {} {}",
        span(0),
        span(1)
    );
}
