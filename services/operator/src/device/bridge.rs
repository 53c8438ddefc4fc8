//! The device bridge: every sample a device sends is checked before it can
//! move the robot (finite, in range, not too fast, from the one device that
//! drives), and each tick it turns the latest good sample into the
//! operator's input. A device that goes quiet holds the robot: the input is
//! marked invalid, so ik-blend commands no motion, and the held ticks are
//! counted.
//!
//! Motion is clutched and relative: while the clutch is held the target
//! wrist moves from where the robot was when it engaged (velocity devices
//! integrate their velocity, pose devices follow their own motion since the
//! clutch engaged); released, the target stays. So a person can re-grip a
//! device, or come back to it, without the robot jumping.

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use shared_types::Embodiment;
use shared_types::{
    DeviceKind, DeviceMode, DeviceSample, FINGERTIP_VALUES, Observation, OperatorInput,
    OperatorSource, TaskId,
};

use crate::hand_shape::{CLOSURE_RATE, local_fingertips};

/// A sample older than this no longer drives (ns): the robot holds.
pub const STALE_NS: u64 = 250_000_000;
/// Another device may take over once the driving one is silent this long (ns).
pub const OWNER_TIMEOUT_NS: u64 = 1_000_000_000;
/// Samples a device may send per second; more are dropped.
pub const MAX_SAMPLES_PER_SECOND: u32 = 250;
/// Top speed of a velocity device at full deflection (m/s).
pub const MAX_LINEAR_SPEED: f64 = 0.15;
/// Top turn rate of a velocity device at full deflection (rad/s).
pub const MAX_ANGULAR_SPEED: f64 = 0.8;
/// Fastest a pose device may move the target (m/s): a tracker's glitch (a
/// hand lost and found elsewhere) is a jump, not a motion to follow.
pub const MAX_POSE_SPEED: f64 = 1.0;
/// The target stays this close to the robot's TCP (m): a robot held back
/// (a contact, a limit) is not left with a far target to lunge to.
pub const MAX_LEAD: f64 = 0.05;
/// Fraction of the TCP's distance to the target the reported hand moves
/// per tick (the bridge closes the loop as a person watching the robot
/// does: ik-blend moves the robot by the hand's motion, so a robot that
/// sags or lags is brought back onto the target).
const CORRECTION_GAIN: f64 = 0.5;
/// The box the target wrist stays in (m, base frame): over the table, in
/// the arm's reach.
pub const WORKSPACE: ([f64; 3], [f64; 3]) = ([0.1, -0.6, 0.0], [0.9, 0.6, 0.8]);
/// How far a pose device's reports may be from its frame's origin (m).
const MAX_DEVICE_RANGE: f32 = 3.0;

/// Why a sample was dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DeviceDrop {
    /// A value is not finite, or the kind or mode is unknown.
    Malformed,
    /// A value is outside its range.
    OutOfRange,
    /// The device sends faster than [`MAX_SAMPLES_PER_SECOND`].
    RateLimited,
    /// Another device drives.
    OtherDevice,
    /// Not newer than the device's last sample.
    OutOfOrder,
}

/// The bridge's counters.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BridgeCounters {
    /// Samples taken.
    pub accepted: u64,
    /// Samples dropped, by reason: malformed, out of range, rate limited,
    /// another device, out of order.
    pub dropped: [u64; 5],
    /// Ticks the robot was held because no device drove.
    pub held_ticks: u64,
    /// Samples that drove a tick, and the sum and the largest of their
    /// ages then (from arriving at their source to the tick's input, ns):
    /// the bridge's part of the input-to-command latency.
    pub used: u64,
    /// Sum of the used samples' ages (ns).
    pub age_sum_ns: u64,
    /// The largest used sample's age (ns).
    pub age_max_ns: u64,
}

/// Where a clutch engaged: the device's pose and the target's then.
#[derive(Debug, Clone, Copy)]
struct Anchor {
    device_position: Vector3<f64>,
    device_orientation: UnitQuaternion<f64>,
    target_position: Vector3<f64>,
    target_orientation: UnitQuaternion<f64>,
}

/// The bridge of one operator stage.
#[derive(Debug)]
pub struct DeviceBridge {
    task: TaskId,
    period_s: f64,
    latest: Option<DeviceSample>,
    /// Per device: (window start, samples in it) for the rate limit.
    window: (u32, u64, u32),
    target: Option<(Vector3<f64>, UnitQuaternion<f64>)>,
    /// The hand position reported last (ik-blend reads its motion).
    reported: Option<Vector3<f64>>,
    /// The sample (device, sequence) that last drove a tick.
    last_used: Option<(u32, u64)>,
    anchor: Option<Anchor>,
    closure: f64,
    episode: Option<u64>,
    counters: BridgeCounters,
}

fn v3(a: [f32; 3]) -> Vector3<f64> {
    Vector3::new(f64::from(a[0]), f64::from(a[1]), f64::from(a[2]))
}

fn quat(q: [f32; 4]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(
        f64::from(q[3]),
        f64::from(q[0]),
        f64::from(q[1]),
        f64::from(q[2]),
    ))
}

fn in_unit_range(v: &[f32]) -> bool {
    v.iter().all(|x| (-1.0..=1.0).contains(x))
}

/// The range checks of a sample (its values known finite).
fn in_range(s: &DeviceSample) -> bool {
    let norm: f32 = s.orientation.iter().map(|x| x * x).sum::<f32>().sqrt();
    (0.0..=1.0).contains(&s.grip)
        && in_unit_range(&s.linear)
        && in_unit_range(&s.angular)
        && s.position.iter().all(|x| x.abs() <= MAX_DEVICE_RANGE)
        && (0.9..=1.1).contains(&norm)
        && s.fingertips
            .chunks(3)
            .all(|t| (0..3).all(|k| (t[k] - s.position[k]).abs() <= 0.3) || s.has_fingertips == 0)
}

impl DeviceBridge {
    /// The bridge for `task`, ticks of `period_s`.
    pub fn new(task: TaskId, period_s: f64) -> Self {
        Self {
            task,
            period_s,
            latest: None,
            window: (u32::MAX, 0, 0),
            target: None,
            reported: None,
            last_used: None,
            anchor: None,
            closure: 0.0,
            episode: None,
            counters: BridgeCounters::default(),
        }
    }

    /// The counters so far.
    pub fn counters(&self) -> BridgeCounters {
        self.counters
    }

    /// The robot's wrist orientation in the convention ik-blend reads: the
    /// arm's TCP frame of its kinematics (from the measured joints), or the
    /// hand's palm as the simulation reports it.
    fn robot_orientation(&self, obs: &Observation) -> UnitQuaternion<f64> {
        // As the surrogate sees it; a non-finite one holds the robot below.
        crate::view::tcp_orientation(self.task, obs).unwrap_or_else(UnitQuaternion::identity)
    }

    /// Counts a message that was not even a sample (unreadable JSON).
    pub fn count_malformed(&mut self) {
        self.counters.dropped[DeviceDrop::Malformed as usize] += 1;
    }

    /// Checks `sample`, arrived at `now_ns`, and keeps it when good.
    pub fn on_sample(&mut self, sample: &DeviceSample, now_ns: u64) -> Result<(), DeviceDrop> {
        let result = self.check(sample, now_ns);
        match result {
            Ok(()) => {
                self.counters.accepted += 1;
                self.latest = Some(*sample);
            }
            Err(why) => self.counters.dropped[why as usize] += 1,
        }
        result
    }

    fn check(&mut self, s: &DeviceSample, now_ns: u64) -> Result<(), DeviceDrop> {
        let finite = s
            .linear
            .iter()
            .chain(&s.angular)
            .chain(&s.position)
            .chain(&s.orientation)
            .chain(&s.fingertips)
            .chain(core::iter::once(&s.grip))
            .all(|v| v.is_finite());
        if !finite || DeviceKind::try_from(s.kind).is_err() || DeviceMode::try_from(s.mode).is_err()
        {
            return Err(DeviceDrop::Malformed);
        }
        if !in_range(s) {
            return Err(DeviceDrop::OutOfRange);
        }
        if let Some(last) = &self.latest {
            let owner_alive = now_ns.saturating_sub(last.received_ns) < OWNER_TIMEOUT_NS;
            if last.device != s.device && owner_alive {
                return Err(DeviceDrop::OtherDevice);
            }
            if last.device == s.device && s.sequence <= last.sequence {
                return Err(DeviceDrop::OutOfOrder);
            }
            if last.device != s.device {
                // A new device drives: it starts from where the robot is.
                self.target = None;
                self.reported = None;
                self.anchor = None;
            }
        }
        let (device, start, count) = &mut self.window;
        if *device != s.device || now_ns.saturating_sub(*start) >= 1_000_000_000 {
            *device = s.device;
            *start = now_ns;
            *count = 0;
        }
        *count += 1;
        if *count > MAX_SAMPLES_PER_SECOND {
            return Err(DeviceDrop::RateLimited);
        }
        Ok(())
    }

    /// The operator's input for `obs` at `now_ns`: the device's target
    /// wrist, or, without a fresh sample, an invalid input (the robot
    /// holds).
    pub fn on_observation(&mut self, obs: &Observation, now_ns: u64) -> OperatorInput {
        let mut input = OperatorInput {
            tick: obs.tick,
            episode: obs.episode,
            source: OperatorSource::Device as u32,
            stamps: obs.stamps,
            ..OperatorInput::default()
        };
        if self.episode != Some(obs.episode) || obs.episode_step == 0 {
            // The robot is back at its start: the target starts there.
            self.episode = Some(obs.episode);
            self.target = None;
            self.reported = None;
            self.anchor = None;
            self.closure = 0.0;
        }
        let tcp = v3(obs.robot.tcp_position);
        let tcp_q = self.robot_orientation(obs);
        let fresh = self
            .latest
            .filter(|s| now_ns.saturating_sub(s.received_ns) <= STALE_NS);
        let Some(sample) = fresh else {
            self.counters.held_ticks += 1;
            // A short gap (a busy page) goes on from the same target; a
            // device gone for longer starts again from where the robot is.
            let gone = self
                .latest
                .is_none_or(|s| now_ns.saturating_sub(s.received_ns) > OWNER_TIMEOUT_NS);
            if gone {
                self.target = None;
                self.anchor = None;
            }
            // The robot held still this tick: the hand's next motion starts here.
            self.reported = None;
            return input;
        };
        if self.last_used != Some((sample.device, sample.sequence)) {
            self.last_used = Some((sample.device, sample.sequence));
            let age = now_ns.saturating_sub(sample.received_ns);
            self.counters.used += 1;
            self.counters.age_sum_ns += age;
            self.counters.age_max_ns = self.counters.age_max_ns.max(age);
        }
        if !tcp.iter().all(|v| v.is_finite()) {
            self.counters.held_ticks += 1;
            return input;
        }
        let (mut position, mut orientation) = self.target.unwrap_or((tcp, tcp_q));
        let clutched = sample.clutch != 0;
        if sample.mode == DeviceMode::Velocity as u32 {
            self.anchor = None;
            if clutched {
                position += v3(sample.linear) * (MAX_LINEAR_SPEED * self.period_s);
                let turn = v3(sample.angular) * (MAX_ANGULAR_SPEED * self.period_s);
                orientation = UnitQuaternion::from_scaled_axis(turn) * orientation;
            }
        } else if clutched {
            let device_position = v3(sample.position);
            let device_orientation = quat(sample.orientation);
            let anchor = *self.anchor.get_or_insert(Anchor {
                device_position,
                device_orientation,
                target_position: position,
                target_orientation: orientation,
            });
            position = anchor.target_position + (device_position - anchor.device_position);
            orientation = (device_orientation * anchor.device_orientation.inverse())
                * anchor.target_orientation;
        } else {
            self.anchor = None;
        }
        // A step at a person's speed at most, in the workspace, and not far
        // ahead of a robot held back.
        let before = self.target.map_or(tcp, |(p, _)| p);
        let step = position - before;
        let max_step = MAX_POSE_SPEED * self.period_s;
        if step.norm() > max_step {
            position = before + step * (max_step / step.norm());
        }
        let (lo, hi) = WORKSPACE;
        for k in 0..3 {
            position[k] = position[k].clamp(lo[k], hi[k]);
        }
        if (position - tcp).norm() > MAX_LEAD && (position - tcp).norm() > (before - tcp).norm() {
            position = before;
        }
        self.target = Some((position, orientation));
        // ik-blend moves the robot by the reported hand's motion (clutched,
        // relative): the hand moves by part of the TCP's way to the target.
        let correction = (position - tcp) * CORRECTION_GAIN;
        let correction = if correction.norm() > max_step {
            correction * (max_step / correction.norm())
        } else {
            correction
        };
        let hand = self.reported.unwrap_or(tcp) + correction;
        self.reported = Some(hand);

        let q = orientation.into_inner();
        input.wrist_position = [hand.x as f32, hand.y as f32, hand.z as f32];
        input.wrist_orientation = [q.i as f32, q.j as f32, q.k as f32, q.w as f32];
        input.grip = sample.grip;
        match self.task.embodiment() {
            Embodiment::DexterousHand => {
                input.fingertips = self.fingertips(&sample, hand, orientation);
            }
            Embodiment::ArmGripper => {}
        }
        input.valid = 1;
        input
    }

    /// The hand's fingertips: a tracked hand's own, carried to the target
    /// wrist; otherwise the shape of the grip's closure, reached at a
    /// person's speed.
    fn fingertips(
        &mut self,
        sample: &DeviceSample,
        wrist: Vector3<f64>,
        orientation: UnitQuaternion<f64>,
    ) -> [f32; FINGERTIP_VALUES] {
        let mut out = [0.0f32; FINGERTIP_VALUES];
        if sample.has_fingertips != 0 && sample.mode == DeviceMode::Pose as u32 {
            // Each tip relative to the device's wrist, turned as the target is.
            let turn = orientation * quat(sample.orientation).inverse();
            let device = v3(sample.position);
            for (f, tip) in sample.fingertips.chunks(3).enumerate() {
                let p = wrist + turn * (v3([tip[0], tip[1], tip[2]]) - device);
                for k in 0..3 {
                    out[3 * f + k] = p[k] as f32;
                }
            }
            return out;
        }
        let step = CLOSURE_RATE * self.period_s;
        self.closure += (f64::from(sample.grip) - self.closure).clamp(-step, step);
        for (f, tip) in local_fingertips(self.closure).iter().enumerate() {
            let p = wrist + orientation * tip;
            for k in 0..3 {
                out[3 * f + k] = p[k] as f32;
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;
    const DT: f64 = 0.05;

    fn observation(tick: u64, tcp: [f64; 3]) -> Observation {
        let mut obs = Observation {
            tick,
            episode: 1,
            episode_step: tick,
            ..Observation::default()
        };
        obs.robot.tcp_position = tcp.map(|v| v as f32);
        obs
    }

    fn keys(sequence: u64, at: u64, linear: [f32; 3]) -> DeviceSample {
        DeviceSample {
            sequence,
            received_ns: at,
            device: 1,
            clutch: 1,
            linear,
            ..DeviceSample::default()
        }
    }

    /// A robot as ik-blend drives it: the TCP moves by the reported hand's
    /// motion since the last tick, less `sag` in z each tick.
    struct Robot {
        tcp: [f64; 3],
        last_hand: Option<[f64; 3]>,
        sag: f64,
    }

    impl Robot {
        fn new(tcp: [f64; 3], sag: f64) -> Self {
            Self {
                tcp,
                last_hand: None,
                sag,
            }
        }

        /// One tick with `sample` (if any) arriving just before it.
        fn tick(
            &mut self,
            b: &mut DeviceBridge,
            t: u64,
            sample: Option<DeviceSample>,
        ) -> OperatorInput {
            let now = t * 50 * MS;
            if let Some(s) = sample {
                b.on_sample(
                    &DeviceSample {
                        sequence: t,
                        received_ns: now,
                        ..s
                    },
                    now,
                )
                .expect("good sample");
            }
            let input = b.on_observation(&observation(t, self.tcp), now);
            if input.valid == 1 {
                let hand = input.wrist_position.map(f64::from);
                if let Some(last) = self.last_hand {
                    for k in 0..3 {
                        self.tcp[k] += hand[k] - last[k];
                    }
                }
                self.last_hand = Some(hand);
            } else {
                self.last_hand = None;
            }
            self.tcp[2] -= self.sag;
            input
        }
    }

    #[test]
    fn a_held_key_moves_the_robot_at_the_top_speed_and_a_released_one_holds_it() {
        let mut b = DeviceBridge::new(TaskId::GripperPickPlace, DT);
        let mut robot = Robot::new([0.5, 0.0, 0.3], 0.0);
        let ahead = keys(0, 0, [1.0, 0.0, 0.0]);
        let input = robot.tick(&mut b, 1, Some(ahead));
        assert_eq!(input.valid, 1);
        assert_eq!(input.source, OperatorSource::Device as u32);
        for t in 2..=20 {
            robot.tick(&mut b, t, Some(ahead));
        }
        // 20 ticks at 0.15 m/s: 0.15 m, less the loop's lag.
        let run = robot.tcp[0] - 0.5;
        assert!(run > 0.12 && run <= 0.15 + 1e-9, "{run}");
        assert!(robot.tcp[1].abs() < 1e-9 && (robot.tcp[2] - 0.3).abs() < 1e-9);
        let released = DeviceSample { clutch: 0, ..ahead };
        for t in 21..=40 {
            robot.tick(&mut b, t, Some(released));
        }
        let settled = robot.tcp;
        assert!(
            (settled[0] - 0.65).abs() < 1e-3,
            "reaches the target: {settled:?}"
        );
        for t in 41..=60 {
            robot.tick(&mut b, t, Some(released));
        }
        assert!((robot.tcp[0] - settled[0]).abs() < 1e-6, "then holds");
    }

    #[test]
    fn a_sagging_robot_is_held_on_course() {
        let mut b = DeviceBridge::new(TaskId::GripperPickPlace, DT);
        let mut robot = Robot::new([0.5, 0.0, 0.3], 0.002);
        for t in 1..=40 {
            robot.tick(&mut b, t, Some(keys(0, 0, [1.0, 0.0, 0.0])));
        }
        // 2 mm a tick of sag: a relative hand that only moved ahead would
        // have let it fall 8 cm.
        assert!((robot.tcp[2] - 0.3).abs() < 0.006, "{:?}", robot.tcp);
    }

    #[test]
    fn a_blocked_robot_is_not_left_with_a_far_target() {
        let mut b = DeviceBridge::new(TaskId::GripperPickPlace, DT);
        for t in 1..=40u64 {
            let now = t * 50 * MS;
            b.on_sample(&keys(t, now, [1.0, 0.0, 0.0]), now)
                .expect("good");
            b.on_observation(&observation(t, [0.5, 0.0, 0.3]), now);
        }
        let (target, _) = b.target.expect("target");
        assert!((target.x - 0.5) <= MAX_LEAD + 1e-9, "{target:?}");
    }

    #[test]
    fn a_silent_device_holds_the_robot_and_is_counted() {
        let mut b = DeviceBridge::new(TaskId::GripperPickPlace, DT);
        // No device yet.
        assert_eq!(
            b.on_observation(&observation(1, [0.5, 0.0, 0.3]), 0).valid,
            0
        );
        b.on_sample(&keys(1, 0, [1.0, 0.0, 0.0]), 0).expect("good");
        assert_eq!(
            b.on_observation(&observation(2, [0.5, 0.0, 0.3]), 100 * MS)
                .valid,
            1
        );
        // 300 ms on without a sample: held.
        assert_eq!(
            b.on_observation(&observation(3, [0.5, 0.0, 0.3]), 300 * MS)
                .valid,
            0
        );
        assert_eq!(b.counters().held_ticks, 2);
    }

    #[test]
    fn bad_samples_are_dropped_by_reason_and_move_nothing() {
        let mut b = DeviceBridge::new(TaskId::GripperPickPlace, DT);
        let nan = keys(1, 0, [f32::NAN, 0.0, 0.0]);
        assert_eq!(b.on_sample(&nan, 0), Err(DeviceDrop::Malformed));
        assert_eq!(
            b.on_sample(&keys(1, 0, [3.0, 0.0, 0.0]), 0),
            Err(DeviceDrop::OutOfRange)
        );
        let bad_grip = DeviceSample {
            grip: 2.0,
            ..keys(1, 0, [0.0; 3])
        };
        assert_eq!(b.on_sample(&bad_grip, 0), Err(DeviceDrop::OutOfRange));
        let bad_kind = DeviceSample {
            kind: 99,
            ..keys(1, 0, [0.0; 3])
        };
        assert_eq!(b.on_sample(&bad_kind, 0), Err(DeviceDrop::Malformed));
        assert_eq!(
            b.on_observation(&observation(1, [0.5, 0.0, 0.3]), 0).valid,
            0
        );
        b.on_sample(&keys(5, 0, [0.0; 3]), 0).expect("good");
        assert_eq!(
            b.on_sample(&keys(5, MS, [0.0; 3]), MS),
            Err(DeviceDrop::OutOfOrder)
        );
        // A second device while the first drives.
        let other = DeviceSample {
            device: 2,
            ..keys(1, MS, [1.0, 0.0, 0.0])
        };
        assert_eq!(b.on_sample(&other, MS), Err(DeviceDrop::OtherDevice));
        // Once the first is silent for a second, the second may drive.
        let later = DeviceSample {
            device: 2,
            ..keys(2, 1500 * MS, [1.0, 0.0, 0.0])
        };
        assert_eq!(b.on_sample(&later, 1500 * MS), Ok(()));
        assert_eq!(b.counters().dropped, [2, 2, 0, 1, 1]);
    }

    #[test]
    fn a_flood_is_rate_limited() {
        let mut b = DeviceBridge::new(TaskId::GripperPickPlace, 0.001);
        let passed = (1..=1000u64)
            .filter(|&i| {
                b.on_sample(&keys(i, i * 100_000, [0.0; 3]), i * 100_000)
                    .is_ok()
            })
            .count();
        assert_eq!(passed, MAX_SAMPLES_PER_SECOND as usize);
    }

    #[test]
    fn a_pose_device_moves_the_robot_by_its_own_motion_since_the_clutch() {
        let mut b = DeviceBridge::new(TaskId::GripperPickPlace, DT);
        let mut robot = Robot::new([0.5, 0.0, 0.3], 0.0);
        let pose = |y: f32| DeviceSample {
            device: 4,
            kind: DeviceKind::XrController as u32,
            mode: DeviceMode::Pose as u32,
            clutch: 1,
            position: [0.3, 1.2 + y, -0.3],
            ..DeviceSample::default()
        };
        robot.tick(&mut b, 1, Some(pose(0.0)));
        assert!(robot.tcp[1].abs() < 1e-9, "anchored where the robot is");
        for t in 2..=30 {
            robot.tick(&mut b, t, Some(pose(0.03)));
        }
        assert!((robot.tcp[1] - 0.03).abs() < 1e-3, "{:?}", robot.tcp);
        // A jump of the device moves the target at a person's speed at most.
        let before = b.target.expect("target").0;
        robot.tick(&mut b, 31, Some(pose(1.0)));
        let after = b.target.expect("target").0;
        assert!((after - before).norm() <= MAX_POSE_SPEED * DT + 1e-9);
    }

    #[test]
    fn hand_tasks_get_fingertips_from_the_grip() {
        let mut b = DeviceBridge::new(TaskId::HandPickPlace, DT);
        b.on_sample(
            &DeviceSample {
                grip: 1.0,
                ..keys(1, 0, [0.0; 3])
            },
            0,
        )
        .expect("good");
        let input = b.on_observation(&observation(1, [0.45, 0.0, 0.2]), MS);
        assert!(input.fingertips.iter().any(|v| *v != 0.0));
        assert!(input.fingertips.iter().all(|v| v.is_finite()));
    }
}
