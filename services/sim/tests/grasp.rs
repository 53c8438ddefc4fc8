//! The grasp is physical: a scripted IK controller (delta actions only)
//! picks the cube up by friction alone and places it in the container.

mod common;

use common::{CUBE, LIFT, Phase, Variant, run_episode};
use teleop_sim::tasks::pick_place::{CONTAINER_CENTRE, CONTAINER_INNER_SIZE, CONTAINER_WALL_TOP_Z};
use teleop_sim::{EpisodeStatus, PickPlace, SimConfig};

fn check_success(period: f64, seeds: &[u64]) {
    for &seed in seeds {
        let r = run_episode(period, seed, Variant::Normal);
        println!("period {period} seed {seed}: {r:?}");
        let (lift_z, lift_off) = r.lift_record.expect("reached the end of the lift");
        assert!(
            lift_z > r.cube_start[2] + LIFT - 0.01,
            "seed {seed}: cube did not rise with the gripper (z {lift_z})"
        );
        assert!(
            lift_off < 0.005,
            "seed {seed}: cube {lift_off} m from the TCP after the lift"
        );
        assert!(
            r.carry_max_offset < 0.005,
            "seed {seed}: cube slipped in the grasp while carrying ({} m)",
            r.carry_max_offset
        );
        assert_eq!(r.status, EpisodeStatus::Success, "seed {seed}: {r:?}");
        let c = r.cube_end.map(f64::from);
        assert!((c[0] - CONTAINER_CENTRE[0]).abs() < 0.5 * CONTAINER_INNER_SIZE);
        assert!((c[1] - CONTAINER_CENTRE[1]).abs() < 0.5 * CONTAINER_INNER_SIZE);
        assert!(c[2] < CONTAINER_WALL_TOP_Z);
    }
}

#[test]
fn scripted_pick_place_succeeds_at_20hz() {
    check_success(0.05, &[0, 1, 2, 3, 4]);
}

#[test]
fn scripted_pick_place_succeeds_at_10hz() {
    check_success(0.1, &[10, 11, 12, 13, 14]);
}

#[test]
fn scripted_pick_place_succeeds_at_100hz() {
    check_success(0.01, &[20, 21]);
}

#[test]
fn never_closing_the_gripper_never_succeeds() {
    for (period, seed) in [(0.05, 0u64), (0.1, 1)] {
        let r = run_episode(period, seed, Variant::NeverClose);
        println!("never close, period {period}: {r:?}");
        assert_eq!(r.status, EpisodeStatus::Timeout);
        assert!(r.final_phase >= Phase::Retreat, "script ran to its end");
        assert!(
            (f64::from(r.cube_end[2]) - 0.5 * CUBE).abs() < 0.003,
            "cube left the table: {:?}",
            r.cube_end
        );
        let dx = f64::from(r.cube_end[0]) - r.cube_start[0];
        let dy = f64::from(r.cube_end[1]) - r.cube_start[1];
        assert!(dx.hypot(dy) < 0.03, "cube dragged away: {:?}", r.cube_end);
    }
}

#[test]
fn a_cube_still_held_in_the_container_is_no_success() {
    let r = run_episode(0.1, 3, Variant::NeverOpen);
    println!("never open: {r:?}");
    assert_eq!(r.status, EpisodeStatus::Timeout);
    assert!(r.held_at_end, "the cube stays in the closed gripper");
    let c = r.cube_end.map(f64::from);
    assert!((c[0] - CONTAINER_CENTRE[0]).abs() < 0.5 * CONTAINER_INNER_SIZE);
    assert!((c[1] - CONTAINER_CENTRE[1]).abs() < 0.5 * CONTAINER_INNER_SIZE);
    assert!(
        c[2] < CONTAINER_WALL_TOP_Z,
        "held inside the container, below the wall top"
    );
}

#[test]
fn no_attachment_joint_exists() {
    let mut sim = PickPlace::new(SimConfig::default()).unwrap();
    sim.reset(5);
    let world = sim.physics_world();
    assert_eq!(world.impulse_joints.len(), 0, "no impulse joints at all");
    let mbs: Vec<_> = world.multibody_joints.multibodies().collect();
    assert_eq!(mbs.len(), 1, "only the arm is a multibody");
    // base + 7 links + 2 fingers
    assert_eq!(mbs[0].num_links(), 10);
}
