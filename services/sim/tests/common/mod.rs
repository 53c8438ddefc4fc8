//! Shared test helpers: a scripted top-down pick-and-place controller that
//! drives the simulator only through delta actions computed with the
//! kinematics crate's IK.

#![allow(dead_code)]

use nalgebra::{Isometry3, Translation3, Vector3};
use teleop_kinematics::fk::forward_kinematics;
use teleop_kinematics::ik::IkSolver;
use teleop_kinematics::panda::{DOF, HOME};
use teleop_sim::tasks::pick_place::{CUBE_SIZE, TARGET_POSITION};
use teleop_sim::{EpisodeStatus, PickPlace, SimConfig};

/// Phases of the scripted controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Phase {
    PreGrasp,
    Descend,
    Close,
    Lift,
    Carry,
    Lower,
    Open,
    Retreat,
}

/// Height of the lift above the cube's start (m).
pub const LIFT: f64 = 0.15;

/// Scripted controller state.
pub struct Scripted {
    pub phase: Phase,
    phase_ticks: u32,
    /// Commanded TCP position (moves toward the phase waypoint at a capped speed).
    p_cmd: Vector3<f64>,
    waypoint: Vector3<f64>,
    /// Gripper target: closed (true) or open.
    closed: bool,
    /// Never close the gripper (negative control).
    pub never_close: bool,
    /// Never open the gripper again once closed (negative control).
    pub never_open: bool,
    ik: IkSolver,
    rot: nalgebra::UnitQuaternion<f64>,
    cube_xy: [f64; 2],
    cube_z: f64,
    /// Cube height and cube-TCP distance recorded at the end of the lift.
    pub lift_record: Option<(f64, f64)>,
    /// Worst cube-TCP distance seen while carrying.
    pub carry_max_offset: f64,
    period: f64,
}

fn v(a: [f32; 3]) -> Vector3<f64> {
    Vector3::new(a[0] as f64, a[1] as f64, a[2] as f64)
}

impl Scripted {
    pub fn new(sim: &PickPlace, variant: Variant) -> Self {
        let home = forward_kinematics(&HOME);
        let cube = v(sim.cube_position());
        let tcp = v(sim.robot_state().tcp_position);
        let mut s = Self {
            phase: Phase::PreGrasp,
            phase_ticks: 0,
            p_cmd: tcp,
            waypoint: tcp,
            closed: false,
            never_close: variant == Variant::NeverClose,
            never_open: variant == Variant::NeverOpen,
            ik: IkSolver::default(),
            rot: home.rotation,
            cube_xy: [cube.x, cube.y],
            cube_z: cube.z,
            lift_record: None,
            carry_max_offset: 0.0,
            period: sim.config().control_period,
        };
        s.enter(Phase::PreGrasp);
        s
    }

    fn enter(&mut self, phase: Phase) {
        self.phase = phase;
        self.phase_ticks = 0;
        let [cx, cy] = self.cube_xy;
        let t = TARGET_POSITION;
        self.waypoint = match phase {
            Phase::PreGrasp => Vector3::new(cx, cy, self.cube_z + 0.12),
            Phase::Descend | Phase::Close => Vector3::new(cx, cy, self.cube_z),
            Phase::Lift => Vector3::new(cx, cy, self.cube_z + LIFT),
            Phase::Carry => Vector3::new(t[0], t[1], self.cube_z + LIFT),
            Phase::Lower | Phase::Open => Vector3::new(t[0], t[1], t[2] + 0.008),
            Phase::Retreat => Vector3::new(t[0], t[1], t[2] + 0.15),
        };
        if phase == Phase::Close && !self.never_close {
            self.closed = true;
        }
        if phase == Phase::Open && !self.never_open {
            self.closed = false;
        }
    }

    fn speed(&self) -> f64 {
        match self.phase {
            Phase::Descend | Phase::Lower => 0.08,
            _ => 0.2,
        }
    }

    /// Computes this tick's action from the measured state.
    pub fn action(&mut self, sim: &PickPlace) -> [f32; 8] {
        let st = sim.robot_state();
        let tcp = v(st.tcp_position);
        let cube = v(sim.cube_position());
        let at_waypoint =
            (self.p_cmd - self.waypoint).norm() < 1e-6 && (tcp - self.waypoint).norm() < 0.004;
        let secs = self.phase_ticks as f64 * self.period;
        let next = match self.phase {
            Phase::PreGrasp if at_waypoint => Some(Phase::Descend),
            Phase::Descend if at_waypoint => Some(Phase::Close),
            Phase::Close if secs >= 0.6 => Some(Phase::Lift),
            Phase::Lift if at_waypoint && secs >= 0.3 => {
                self.lift_record = Some((cube.z, (cube - tcp).norm()));
                Some(Phase::Carry)
            }
            Phase::Carry if at_waypoint => Some(Phase::Lower),
            Phase::Lower if at_waypoint => Some(Phase::Open),
            Phase::Open if secs >= 0.6 && !self.never_open => Some(Phase::Retreat),
            _ => None,
        };
        if let Some(p) = next {
            self.enter(p);
        }
        if self.phase == Phase::Carry {
            self.carry_max_offset = self.carry_max_offset.max((cube - tcp).norm());
        }
        self.phase_ticks += 1;

        // Move the commanded TCP toward the waypoint at a capped speed.
        let step = self.speed() * self.period;
        let d = self.waypoint - self.p_cmd;
        self.p_cmd += if d.norm() > step {
            d * (step / d.norm())
        } else {
            d
        };

        let q: [f64; DOF] = st.arm_q().map(|x| x as f64);
        let target = Isometry3::from_parts(Translation3::from(self.p_cmd), self.rot);
        let sol = self.ik.solve(&target, &q);
        let mut a = [0.0f32; 8];
        for i in 0..DOF {
            a[i] = (sol.q[i] - q[i]) as f32;
        }
        let w_target = if self.closed { 0.0 } else { 0.08 };
        a[7] = (w_target - st.gripper_width as f64) as f32;
        a
    }
}

/// Which scripted behaviour to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variant {
    /// The full pick and place.
    Normal,
    /// The gripper stays open throughout.
    NeverClose,
    /// The gripper closes on the cube and never opens.
    NeverOpen,
}

/// Outcome of one scripted episode.
#[derive(Debug)]
pub struct EpisodeResult {
    pub status: EpisodeStatus,
    pub ticks: u64,
    pub final_phase: Phase,
    pub lift_record: Option<(f64, f64)>,
    pub carry_max_offset: f64,
    pub cube_start: [f64; 3],
    pub cube_end: [f32; 3],
    pub held_at_end: bool,
}

/// Runs one scripted episode to its end.
pub fn run_episode(control_period: f64, seed: u64, variant: Variant) -> EpisodeResult {
    let cfg = SimConfig {
        control_period,
        ..SimConfig::default()
    };
    let mut sim = PickPlace::new(cfg).expect("valid config");
    sim.reset(seed);
    let mut ctl = Scripted::new(&sim, variant);
    let status = loop {
        let a = ctl.action(&sim);
        let rep = sim.apply_action(&a);
        assert!(!rep.rejected);
        let s = sim.step();
        if s != EpisodeStatus::Running {
            break s;
        }
    };
    EpisodeResult {
        status,
        ticks: sim.elapsed_ticks(),
        final_phase: ctl.phase,
        lift_record: ctl.lift_record,
        carry_max_offset: ctl.carry_max_offset,
        cube_start: sim.cube_start(),
        cube_end: sim.cube_position(),
        held_at_end: sim.is_cube_held(),
    }
}

/// Cube edge (m), re-exported for the tests.
pub const CUBE: f64 = CUBE_SIZE;
