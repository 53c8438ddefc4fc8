//! The two surrogate profiles. Times are in seconds and speeds in m/s so a
//! profile behaves the same at any tick rate.

use crate::OperatorSkill;

/// How a surrogate operator moves and errs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OperatorParams {
    /// Top hand speed (m/s).
    pub max_speed: f64,
    /// Natural frequency of the hand's approach to a goal (rad/s).
    pub natural_frequency: f64,
    /// Damping ratio of that approach (< 1 overshoots).
    pub damping_ratio: f64,
    /// White noise on the hand position per tick (m, std).
    pub position_noise: f64,
    /// Tremor amplitude (m) and frequency (Hz).
    pub tremor: (f64, f64),
    /// How old the observation the operator reacts to is (s).
    pub reaction_lag: f64,
    /// Hesitations per second and how long each lasts (s).
    pub hesitation: (f64, f64),
    /// Wrong moves per second, their duration (s) and speed (m/s).
    pub wrong_move: (f64, f64, f64),
    /// Std of the grasp height error (m) and of the horizontal aim (m).
    pub grasp_error: (f64, f64),
    /// Probability of closing the hand before reaching the cube.
    pub early_close: f64,
    /// Std of the horizontal placement error over the container (m).
    pub place_error: f64,
    /// Distance at which a phase goal counts as reached (m).
    pub tolerance: f64,
    /// How long the operator waits for the gripper to close or open (s).
    pub grip_wait: f64,
    /// Accidental hand openings per second while holding the cube.
    pub drop_rate: f64,
}

impl OperatorParams {
    /// The skilled surrogate: smooth, accurate, quick to react.
    pub const SKILLED: Self = Self {
        max_speed: 0.25,
        natural_frequency: 6.0,
        damping_ratio: 1.0,
        position_noise: 0.0005,
        tremor: (0.0005, 8.0),
        reaction_lag: 0.1,
        hesitation: (0.0, 0.0),
        wrong_move: (0.0, 0.0, 0.0),
        grasp_error: (0.001, 0.002),
        early_close: 0.0,
        place_error: 0.01,
        tolerance: 0.012,
        grip_wait: 0.6,
        drop_rate: 0.0,
    };

    /// The unskilled surrogate: noisy, laggy, hesitant, overshoots,
    /// sometimes wrong.
    pub const UNSKILLED: Self = Self {
        max_speed: 0.12,
        natural_frequency: 4.0,
        damping_ratio: 0.35,
        position_noise: 0.003,
        tremor: (0.004, 7.0),
        reaction_lag: 0.5,
        hesitation: (0.25, 1.5),
        wrong_move: (0.15, 0.6, 0.15),
        grasp_error: (0.01, 0.015),
        early_close: 0.35,
        place_error: 0.05,
        tolerance: 0.02,
        grip_wait: 0.4,
        drop_rate: 0.08,
    };

    /// The profile for `skill`.
    pub fn for_skill(skill: OperatorSkill) -> Self {
        match skill {
            OperatorSkill::Skilled => Self::SKILLED,
            OperatorSkill::Unskilled => Self::UNSKILLED,
        }
    }
}
