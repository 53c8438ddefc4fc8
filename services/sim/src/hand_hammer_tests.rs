//! The hammer and nail's mechanism (issue 12): the wood holds the nail
//! against any push below its friction, a scripted wrap grasp lifts the
//! hammer out of its holder, the hammer pressed on the nail leaves it,
//! blows drive it; the board is drawn in its square.
//!
//! Measured 2026-12-19 with these scripts while choosing the constants: a
//! 3.2 cm thick handle slid out of the wrap (the hammer stayed in its
//! holder); 5.2 cm held; wrapped 12 cm up the handle, the head swung
//! out of the hand while carried or struck (0 of 6 planned episodes),
//! 8.5 cm up (next to the head) held (6 of 6). With the hand's base uncapped (its motors are
//! 1e5 N/m springs) a slow press sank the nail at any friction up to the
//! 400 N tried; with the base's 50 N cap and a 75 N nail, slow presses
//! moved it 0.2 mm in 8 and blows at the wrist's top speed (0.5 m/s)
//! sank it 1.5-4 mm each; a 60 N nail took 1.4 cm from the first blow
//! (the capped hand pushes on after the blow, leaving little margin).

use nalgebra::{Isometry3, Translation3, Vector3};
use rapier3d::prelude::*;
use teleop_kinematics::hand::{FINGER_JOINTS, WRIST_MAX_SPEED};

use crate::config::SimConfig;
use crate::hand_episode::HandTask;
use crate::tasks::hand_hammer::{
    BOARD_NOMINAL, GRIP_HEIGHT, HANDLE_RADIUS, HandHammer, NAIL_FRICTION, SUCCESS_DEPTH,
    board_centre_for_seed, side_grasp_orientation,
};

fn hammer(seed: u64) -> HandHammer {
    let mut d = HandHammer::new(SimConfig::default()).expect("hammer");
    d.reset(seed);
    d
}

fn steps(d: &mut HandHammer, n: usize) {
    for _ in 0..n {
        d.task.before_substep(&mut d.world);
        d.world.step();
    }
}

fn seconds(d: &HandHammer, s: f64) -> usize {
    (s / f64::from(d.world.integration_parameters.dt)).round() as usize
}

#[test]
fn the_wood_holds_the_nail_below_its_friction_and_lets_it_slide_above() {
    for (factor, moves) in [(0.1, false), (0.9, false), (1.1, true)] {
        let mut d = hammer(3);
        let push = (factor * NAIL_FRICTION) as f32;
        d.world.bodies[d.task.nail].add_force(Vec3::new(0.0, 0.0, -push), true);
        let n = seconds(&d, 0.5);
        steps(&mut d, n);
        let depth = d.nail_depth();
        if moves {
            assert!(depth > 0.01, "{push} N: depth {depth}");
        } else {
            assert!(depth.abs() < 1e-4, "{push} N: depth {depth}");
        }
    }
}

/// The scripted hand: the wrist's target moved in a straight line at a
/// speed, the fingers held at `q`.
struct Script {
    d: HandHammer,
    target: Vector3<f64>,
    q: [f64; FINGER_JOINTS],
}

impl Script {
    fn at(p: Vector3<f64>) -> Isometry3<f64> {
        Isometry3::from_parts(Translation3::from(p), side_grasp_orientation())
    }

    fn go(&mut self, to: Vector3<f64>, speed: f64) {
        let dt = f64::from(self.d.world.integration_parameters.dt);
        let from = self.target;
        let n = ((to - from).norm() / (speed * dt)).ceil().max(1.0) as usize;
        let point = |k: usize| from + (to - from) * (k.min(n) as f64 / n as f64);
        for k in 1..=n {
            let (a, b) = (Self::at(point(k)), Self::at(point(k + 1)));
            self.d
                .hand
                .drive_toward(&mut self.d.world, (&a, &self.q), (&b, &self.q), dt);
            steps(&mut self.d, 1);
        }
        self.target = to;
    }

    fn hold(&mut self, s: f64) {
        let at = Self::at(self.target);
        self.d.hand.drive(&mut self.d.world, &at, &self.q);
        let n = seconds(&self.d, s);
        steps(&mut self.d, n);
    }

    fn face(&self) -> Vector3<f64> {
        self.d.hammer_pose().translation.vector
    }

    fn nail(&self) -> Vector3<f64> {
        let n = self.d.world.bodies[self.d.task.nail].translation();
        Vector3::new(f64::from(n.x), f64::from(n.y), f64::from(n.z))
    }

    /// The wrist target that puts the striking face `dz` above the nail,
    /// the hammer held as it is now.
    fn over_nail(&self, dz: f64) -> Vector3<f64> {
        let held = self.d.hand.wrist(&self.d.world).translation.vector - self.face();
        self.nail() + held + Vector3::new(0.0, 0.0, dz)
    }
}

/// Grasps the hammer with the side wrap (the palm on the handle, the
/// fingers round its far side), lifts it 10 cm and brings its face 6 cm
/// over the nail. Returns the script and the face's height after the lift.
fn grasp_and_carry(seed: u64) -> (Script, f64) {
    let d = hammer(seed);
    let grip = d.hammer_pose().translation.vector + Vector3::new(0.0, 0.0, GRIP_HEIGHT);
    let grasp = grip + Vector3::new(-(HANDLE_RADIUS + 0.013), 0.08, 0.0);
    let start = grasp - Vector3::new(0.06, 0.0, 0.0);
    let mut s = Script {
        d,
        target: start,
        q: [0.0; FINGER_JOINTS],
    };
    s.hold(0.5);
    s.go(grasp, 0.1);
    for j in [1, 5, 9, 14] {
        s.q[j] = 1.5;
    }
    s.hold(0.25);
    for j in [2, 6, 10, 15] {
        s.q[j] = 1.0;
    }
    s.q[18] = 1.0;
    s.q[21] = 0.6;
    s.hold(0.4);
    s.go(grasp + Vector3::new(0.0, 0.0, 0.10), 0.1);
    s.hold(1.0);
    let lifted = s.face().z;
    let above = s.over_nail(0.06);
    s.go(above, 0.1);
    s.hold(0.5);
    (s, lifted)
}

/// Brings the face down onto the nail at `speed` to a target `press`
/// below its head and back up; returns the nail's depth after.
fn strike(s: &mut Script, speed: f64, press: f64) -> f64 {
    let down = s.over_nail(-press);
    let up = s.over_nail(0.06);
    s.go(up, 0.3);
    s.go(down, speed);
    s.hold(0.1);
    s.go(up, 0.3);
    s.d.nail_depth()
}

#[test]
fn a_wrap_lifts_the_hammer_which_pressed_on_the_nail_leaves_it_and_blows_drive_it() {
    let (mut s, lifted) = grasp_and_carry(3);
    assert!(lifted > 0.08, "the hammer's face rose to {lifted} m");
    // Lowered onto the nail and left resting on it: a light touch.
    let rested = strike(&mut s, 0.02, 0.002);
    assert!(rested < 2e-4, "resting: {rested}");
    // Pressed slowly 2 cm past the nail's head, three times: the hand's
    // full push through its grip, capped below the wood's hold.
    let pressed = (0..3).map(|_| strike(&mut s, 0.05, 0.02)).last();
    assert!(pressed < Some(0.003), "pressed: {pressed:?}");
    // Struck at the wrist's top speed: each blow sinks it further.
    let blows: Vec<f64> = (0..12)
        .map(|_| strike(&mut s, WRIST_MAX_SPEED, 0.02))
        .collect();
    let last = blows[blows.len() - 1];
    assert!(last >= SUCCESS_DEPTH, "depth after each blow {blows:?}");
    assert!(
        blows[0] - pressed.unwrap_or(0.0) < 0.01,
        "one blow drove it {} m",
        blows[0]
    );
}

#[test]
fn the_board_is_drawn_in_its_square() {
    let side = f64::from(shared_types::TaskId::HandToolUse.spec().randomisation_side);
    let mut seen = Vec::new();
    for seed in 0..40 {
        let d = hammer(seed);
        let b = d.board_centre();
        assert_eq!(b, board_centre_for_seed(seed));
        let n = BOARD_NOMINAL;
        assert!((b[0] - n[0]).abs() <= side / 2.0 && (b[1] - n[1]).abs() <= side / 2.0);
        let nail = d.world.bodies[d.task.nail].translation();
        assert!((f64::from(nail.x) - b[0]).abs() < 1e-6 && (f64::from(nail.y) - b[1]).abs() < 1e-6);
        seen.push(b);
    }
    let spread = |k: usize| {
        let v: Vec<f64> = seen.iter().map(|b| b[k]).collect();
        v.iter().cloned().fold(f64::MIN, f64::max) - v.iter().cloned().fold(f64::MAX, f64::min)
    };
    assert!(spread(0) > 0.07 && spread(1) > 0.07, "boards {seen:?}");
}

#[test]
fn the_hammer_observation_is_the_catalog_layout() {
    use crate::task::SimTask;
    let d = hammer(7);
    let spec = shared_types::TaskId::HandToolUse.spec();
    let mut obs = vec![0.0f32; spec.observation_dim];
    SimTask::observe(&d, &mut obs);
    let field = |name: &str| {
        let f = spec.observation_field(name).expect("field");
        obs[f.range()].to_vec()
    };
    let h = d.hammer_pose();
    let face: Vec<f32> = h.translation.vector.iter().map(|&v| v as f32).collect();
    assert_eq!(field("hammer_position"), face);
    assert_eq!(
        field("wrist_position"),
        SimTask::robot_state(&d).tcp_position.to_vec()
    );
    let nail = field("nail_position");
    let b = d.board_centre();
    let top = crate::tasks::hand_hammer::board_top() + crate::tasks::hand_hammer::NAIL_PROTRUSION;
    assert!((f64::from(nail[0]) - b[0]).abs() < 1e-5);
    assert!((f64::from(nail[2]) - top).abs() < 1e-4, "nail {nail:?}");
    for name in ["hammer_orientation", "nail_orientation"] {
        let q = field(name);
        assert!((q[3] - 1.0).abs() < 1e-3, "{name} {q:?}");
    }
}

/// The hand itself cannot drive the nail: a bare hand thrown at the nail's
/// head at the wrist's top speed, its lowest fingertip aimed 2 cm through
/// it, leaves the nail where it was. (The simulated hand is rigid and
/// heavier than the hammer, so before the nail stopped meeting it, agents
/// that never lifted the hammer drove the nail with their fingers.)
#[test]
fn the_bare_hand_cannot_drive_the_nail() {
    use crate::task::SimTask;
    let d = hammer(3);
    let start = d.hand.wrist(&d.world).translation.vector;
    let mut s = Script {
        d,
        target: start,
        q: [0.0; FINGER_JOINTS],
    };
    s.hold(0.5);
    let spec = shared_types::TaskId::HandToolUse.spec();
    let tips = spec.observation_field("fingertips").expect("fingertips");
    let mut obs = vec![0.0f32; spec.observation_dim];
    SimTask::observe(&s.d, &mut obs);
    let lowest = obs[tips.range()]
        .chunks(3)
        .map(|t| Vector3::new(f64::from(t[0]), f64::from(t[1]), f64::from(t[2])))
        .min_by(|a, b| a.z.total_cmp(&b.z))
        .expect("five fingertips");
    let wrist_from_tip = s.d.hand.wrist(&s.d.world).translation.vector - lowest;
    let at_nail = |s: &Script, dz: f64| s.nail() + wrist_from_tip + Vector3::new(0.0, 0.0, dz);
    let up = at_nail(&s, 0.06);
    s.go(up, 0.1);
    s.hold(0.5);
    for _ in 0..12 {
        let (down, up) = (at_nail(&s, -0.02), at_nail(&s, 0.06));
        s.go(down, WRIST_MAX_SPEED);
        s.hold(0.1);
        s.go(up, 0.3);
    }
    let depth = s.d.nail_depth();
    assert!(depth < 1e-3, "the bare hand drove the nail {depth} m");
}
