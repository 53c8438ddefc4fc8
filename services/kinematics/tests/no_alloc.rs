//! FK, the Jacobian and IK, the arm's and the hand's, never touch the heap (counted by a wrapping
//! global allocator; this test binary runs only this one test).

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use nalgebra::{Isometry3, Vector3};
use teleop_kinematics::hand::{
    FINGER_JOINTS, Finger, HandIkConfig, HandTargets, fingertip_jacobian, fingertips, solve_hand,
};
use teleop_kinematics::{IkSolver, forward_kinematics, jacobian, link_frames};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator unchanged, only counting calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn kinematics_and_ik_do_not_allocate() {
    let q = [0.3, -0.4, 0.2, -2.0, 0.25, 1.9, 0.4];
    let solver = IkSolver::default();
    let pose = forward_kinematics(&q);
    let near = Isometry3::from_parts(
        (pose.translation.vector + Vector3::new(0.01, 0.0, 0.0)).into(),
        pose.rotation,
    );
    let far = Isometry3::from_parts(Vector3::new(3.0, 0.0, 0.0).into(), pose.rotation);
    let open = [0.0; FINGER_JOINTS];
    let mut bent = [0.4; FINGER_JOINTS];
    bent[12] = 0.2;
    let hand = HandTargets {
        wrist: pose,
        tips: fingertips(&pose, &bent),
    };
    let mut out_of_reach = hand;
    out_of_reach.tips[4] = (pose.translation.vector + Vector3::new(1.0, 0.0, 0.0)).into();
    let hand_config = HandIkConfig::default();
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    let mut sink = 0.0;
    for _ in 0..10 {
        sink += forward_kinematics(&q).translation.x;
        sink += link_frames(&q)[9].translation.y;
        sink += jacobian(&q)[(0, 0)];
        sink += solver.solve(&near, &q).q[0];
        sink += solver.solve(&far, &q).q[0];
        sink += fingertips(&pose, &bent)[0].x;
        sink += fingertip_jacobian(&pose, Finger::Thumb, &bent)[(0, 0)];
        sink += solve_hand(&hand, &open, &hand_config).q[1];
        sink += solve_hand(&out_of_reach, &open, &hand_config).q[20];
    }
    let after = ALLOCATIONS.load(Ordering::SeqCst);
    assert!(sink.is_finite());
    assert_eq!(after - before, 0, "heap allocations in the hot path");
}
