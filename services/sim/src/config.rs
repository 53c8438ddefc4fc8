//! Configuration of the pick-and-place simulation and its validation.

use thiserror::Error;

/// Errors raised by the simulator.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SimError {
    /// A [`SimConfig`] field holds an unusable value.
    #[error("invalid config field `{field}`: {reason}")]
    InvalidConfig {
        /// Name of the offending field.
        field: &'static str,
        /// Why the value was refused.
        reason: String,
    },
    /// The rapier scene could not be assembled (a multibody joint was refused).
    #[error("scene construction failed: {0}")]
    Scene(String),
    /// The task is in the catalog but this build does not simulate it.
    #[error("task `{0}` is in the catalog but not simulated")]
    NotSimulated(&'static str),
}

/// Timing and solver settings of a simulation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimConfig {
    /// Simulated seconds per control tick (one [`crate::SimTask::step`]),
    /// e.g. 0.1 at 10 Hz. Rounded to a whole number of physics steps.
    pub control_period: f64,
    /// Nominal physics time step (s). Default 1/240. The step used is
    /// [`Self::effective_physics_dt`].
    pub physics_dt: f64,
    /// Rapier solver iterations per physics step (they act as substeps) of
    /// the gripper tasks. Default 4. Hand tasks use their own
    /// (`HAND_SOLVER_ITERATIONS` x `HAND_PGS_ITERATIONS`).
    pub solver_iterations: usize,
    /// Episode length limit in simulated seconds. Default 30.
    pub episode_timeout: f64,
    /// Fastest commanded change of the gripper width (m/s). Default 0.1.
    pub gripper_max_speed: f64,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            control_period: 0.05,
            physics_dt: 1.0 / 240.0,
            solver_iterations: 4,
            episode_timeout: 30.0,
            gripper_max_speed: teleop_kinematics::panda::GRIPPER_MAX_SPEED,
        }
    }
}

fn positive_finite(field: &'static str, v: f64) -> Result<(), SimError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(SimError::InvalidConfig {
            field,
            reason: format!("must be finite and > 0, got {v}"),
        })
    }
}

impl SimConfig {
    /// Checks every field; the error names the first bad one.
    ///
    /// Requirements: all times and speeds finite and positive, `physics_dt`
    /// (and [`Self::effective_physics_dt`]) at most 0.05 s and at most
    /// `control_period` (a tick is `round(control_period / physics_dt)` >= 1
    /// physics steps, at most 100 000), `solver_iterations` in 1..=64.
    pub fn validate(&self) -> Result<(), SimError> {
        positive_finite("control_period", self.control_period)?;
        positive_finite("physics_dt", self.physics_dt)?;
        if self.physics_dt > 0.05 {
            return Err(SimError::InvalidConfig {
                field: "physics_dt",
                reason: format!("must be <= 0.05 s, got {}", self.physics_dt),
            });
        }
        if self.physics_dt > self.control_period {
            return Err(SimError::InvalidConfig {
                field: "physics_dt",
                reason: format!(
                    "must not exceed control_period ({}), got {}",
                    self.control_period, self.physics_dt
                ),
            });
        }
        if self.control_period / self.physics_dt > 100_000.0 {
            return Err(SimError::InvalidConfig {
                field: "control_period",
                reason: "more than 100000 physics steps per tick".to_string(),
            });
        }
        if self.effective_physics_dt() > 0.05 {
            return Err(SimError::InvalidConfig {
                field: "physics_dt",
                reason: format!(
                    "the step that divides control_period, {} s, exceeds 0.05 s",
                    self.effective_physics_dt()
                ),
            });
        }
        if !(1..=64).contains(&self.solver_iterations) {
            return Err(SimError::InvalidConfig {
                field: "solver_iterations",
                reason: format!("must be in 1..=64, got {}", self.solver_iterations),
            });
        }
        positive_finite("episode_timeout", self.episode_timeout)?;
        positive_finite("gripper_max_speed", self.gripper_max_speed)?;
        Ok(())
    }

    /// Physics steps per control tick: `round(control_period / physics_dt)`, at least 1.
    pub fn substeps_per_tick(&self) -> usize {
        ((self.control_period / self.physics_dt).round() as usize).max(1)
    }

    /// The physics step actually used: `control_period / substeps_per_tick()`,
    /// so that a tick lasts exactly one control period (equal to
    /// `physics_dt` when it divides `control_period`, e.g. 1/240 at 10 and
    /// 20 Hz; 1/200 at 100 Hz).
    pub fn effective_physics_dt(&self) -> f64 {
        self.control_period / self.substeps_per_tick() as f64
    }
}
