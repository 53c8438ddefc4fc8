//! The corrupted pilots of the prior work on diffusion shared autonomy
//! (Yoneda et al., RSS 2023): a person's intent reaching the robot through
//! an interface that garbles it. The pilot sits between the surrogate and
//! the published input and corrupts the operator's *action*, the motion of
//! its hand from one tick to the next (ik-blend maps hand motion to TCP
//! motion) and its grip:
//!
//! - **noisy**: with probability `rate` a tick starts a random action (a
//!   hand motion of random direction and a speed up to the operator's top
//!   speed, and a random grip), held for a quarter of a second, in place
//!   of the operator's;
//! - **laggy**: with probability `rate` a tick repeats the action sent the
//!   tick before instead of the operator's new one.
//!
//! The surrogate above goes on believing its own hand; it sees what the
//! robot did after its reaction lag and corrects, as a person would.

use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use shared_types::{FINGERTIP_VALUES, OperatorInput};

/// How long a noisy pilot holds a random action (s).
pub const NOISY_HOLD_S: f64 = 0.25;

/// Which corruption, if any.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum PilotKind {
    /// The operator's own actions.
    #[default]
    None,
    /// Random actions in place of the operator's.
    Noisy,
    /// The previous action again in place of the operator's.
    Laggy,
}

impl PilotKind {
    /// Every kind.
    pub const ALL: [PilotKind; 3] = [PilotKind::None, PilotKind::Noisy, PilotKind::Laggy];

    /// The kebab-case name.
    pub const fn name(self) -> &'static str {
        match self {
            PilotKind::None => "none",
            PilotKind::Noisy => "noisy",
            PilotKind::Laggy => "laggy",
        }
    }

    /// The kind named `name`, or an error listing the names.
    pub fn parse(name: &str) -> Result<Self, String> {
        Self::ALL
            .into_iter()
            .find(|k| k.name() == name)
            .ok_or_else(|| format!("unknown pilot {name:?} (none, noisy, laggy)"))
    }
}

/// A pilot: its kind and corruption rate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PilotSpec {
    /// Which corruption.
    pub kind: PilotKind,
    /// Probability per tick, in [0, 1].
    pub rate: f64,
}

impl PilotSpec {
    /// The operator's own actions.
    pub const NONE: PilotSpec = PilotSpec {
        kind: PilotKind::None,
        rate: 0.0,
    };

    /// Its name in tables: `noisy-0.4`, or `none`.
    pub fn label(&self) -> String {
        match self.kind {
            PilotKind::None => "none".to_owned(),
            kind => format!("{}-{}", kind.name(), self.rate),
        }
    }
}

/// The action a pilot sends on: the hand's motion this tick and the grip.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Action {
    motion: Vector3<f64>,
    grip: f32,
}

/// A pilot's state over an episode (see the module docs).
#[derive(Debug, Clone)]
pub struct Pilot {
    spec: PilotSpec,
    /// Top hand motion per tick of a random action (m).
    max_step: f64,
    hold_ticks: u32,
    rng: ChaCha8Rng,
    /// The operator's previous reported wrist (its motion is measured from it).
    last_operator: Option<Vector3<f64>>,
    /// The wrist sent last: the corrupted input's own path.
    last_sent: Option<Vector3<f64>>,
    last_action: Option<Action>,
    random: Option<(Action, u32)>,
}

impl Pilot {
    /// A pilot of `spec` for an operator whose hand moves at most
    /// `max_speed` m/s, at ticks of `period` s.
    pub fn new(spec: PilotSpec, max_speed: f64, period: f64) -> Self {
        Self {
            spec,
            max_step: max_speed * period,
            hold_ticks: ((NOISY_HOLD_S / period).round() as u32).max(1),
            rng: ChaCha8Rng::seed_from_u64(0),
            last_operator: None,
            last_sent: None,
            last_action: None,
            random: None,
        }
    }

    /// What it corrupts with.
    pub fn spec(&self) -> PilotSpec {
        self.spec
    }

    /// Starts an episode with the randomness of `seed`.
    pub fn reset(&mut self, seed: u64) {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
        self.last_operator = None;
        self.last_sent = None;
        self.last_action = None;
        self.random = None;
    }

    /// Corrupts the operator's `input` of this tick in place (wrist
    /// position, grip and, for a hand, the fingertips moved with the
    /// wrist); an invalid input goes through untouched.
    pub fn corrupt(&mut self, input: &mut OperatorInput) {
        if self.spec.kind == PilotKind::None || input.valid == 0 {
            return;
        }
        let operator = Vector3::from(input.wrist_position.map(f64::from));
        let own = Action {
            motion: self
                .last_operator
                .map_or(Vector3::zeros(), |p| operator - p),
            grip: input.grip,
        };
        self.last_operator = Some(operator);
        let action = match self.spec.kind {
            PilotKind::None => own,
            PilotKind::Noisy => self.noisy(own),
            PilotKind::Laggy => match self.last_action {
                Some(last) if self.rng.random_bool(self.spec.rate.clamp(0.0, 1.0)) => last,
                _ => own,
            },
        };
        self.last_action = Some(action);
        let sent = self.last_sent.map_or(operator, |p| p + action.motion);
        self.last_sent = Some(sent);
        let shift = sent - operator;
        input.wrist_position = [sent.x as f32, sent.y as f32, sent.z as f32];
        input.grip = action.grip;
        for tip in input
            .fingertips
            .chunks_exact_mut(3)
            .take(FINGERTIP_VALUES / 3)
        {
            for (v, d) in tip.iter_mut().zip(shift.iter()) {
                *v += *d as f32;
            }
        }
    }

    /// The noisy pilot's action: a random one held for a while, started
    /// with probability `rate` on a tick that holds none.
    fn noisy(&mut self, own: Action) -> Action {
        if let Some((action, left)) = &mut self.random {
            *left -= 1;
            let action = *action;
            if *left == 0 {
                self.random = None;
            }
            return action;
        }
        if !self.rng.random_bool(self.spec.rate.clamp(0.0, 1.0)) {
            return own;
        }
        let direction = Vector3::new(
            self.rng.random_range(-1.0..1.0),
            self.rng.random_range(-1.0..1.0),
            self.rng.random_range(-1.0..1.0),
        )
        .try_normalize(1e-9)
        .unwrap_or_else(Vector3::x);
        let action = Action {
            motion: direction * self.rng.random_range(0.0..=self.max_step),
            grip: if self.rng.random_bool(0.5) { 1.0 } else { 0.0 },
        };
        if self.hold_ticks > 1 {
            self.random = Some((action, self.hold_ticks - 1));
        }
        action
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn input(x: f32, grip: f32) -> OperatorInput {
        OperatorInput {
            wrist_position: [x, 0.0, 0.3],
            grip,
            valid: 1,
            ..OperatorInput::default()
        }
    }

    /// The wrist x and grip a pilot sends for an operator moving +1 mm a
    /// tick with the grip closing at tick 10.
    fn run(spec: PilotSpec, seed: u64) -> Vec<(f32, f32)> {
        let mut pilot = Pilot::new(spec, 0.25, 0.05);
        pilot.reset(seed);
        (0..40)
            .map(|t| {
                let mut i = input(0.001 * t as f32, if t >= 10 { 1.0 } else { 0.0 });
                pilot.corrupt(&mut i);
                (i.wrist_position[0], i.grip)
            })
            .collect()
    }

    #[test]
    fn no_pilot_and_rate_zero_send_the_operators_own_input() {
        let own = run(PilotSpec::NONE, 1);
        for kind in [PilotKind::Noisy, PilotKind::Laggy] {
            let clean = run(PilotSpec { kind, rate: 0.0 }, 1);
            for (a, b) in own.iter().zip(&clean) {
                assert!((a.0 - b.0).abs() < 1e-6 && a.1 == b.1, "{kind:?}");
            }
        }
    }

    #[test]
    fn a_laggy_pilot_repeats_the_last_action_and_a_noisy_one_sends_random_ones() {
        let laggy = run(
            PilotSpec {
                kind: PilotKind::Laggy,
                rate: 1.0,
            },
            2,
        );
        // Every tick repeats the first action (no motion, open): the
        // operator's input never gets through.
        assert!(
            laggy.iter().all(|(x, g)| x.abs() < 1e-6 && *g == 0.0),
            "{laggy:?}"
        );
        let noisy = run(
            PilotSpec {
                kind: PilotKind::Noisy,
                rate: 1.0,
            },
            3,
        );
        let steps: Vec<f32> = noisy.windows(2).map(|w| (w[1].0 - w[0].0).abs()).collect();
        assert!(steps.iter().all(|s| *s <= 0.25 * 0.05 + 1e-6), "{steps:?}");
        assert!(
            steps.iter().any(|s| (s - 0.001).abs() > 1e-4),
            "random motion"
        );
        // The same seed, the same corruption.
        assert_eq!(
            noisy,
            run(
                PilotSpec {
                    kind: PilotKind::Noisy,
                    rate: 1.0
                },
                3
            )
        );
        assert_ne!(
            noisy,
            run(
                PilotSpec {
                    kind: PilotKind::Noisy,
                    rate: 1.0
                },
                4
            )
        );
    }

    #[test]
    fn names_round_trip_and_label_the_rate() {
        for k in PilotKind::ALL {
            assert_eq!(PilotKind::parse(k.name()), Ok(k));
        }
        assert!(PilotKind::parse("drunk").is_err());
        let noisy = PilotSpec {
            kind: PilotKind::Noisy,
            rate: 0.4,
        };
        assert_eq!(noisy.label(), "noisy-0.4");
        assert_eq!(PilotSpec::NONE.label(), "none");
    }
}
