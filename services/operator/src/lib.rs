//! The operator: what a hand tracker reports each tick (wrist pose, grip,
//! and for the dexterous hand the fingertips).
//!
//! Here the human is a surrogate: [`SurrogateOperator`] watches the
//! observation like a person watching the robot and moves its "hand"
//! through its task's phases ([`TaskPlan`], one per task in [`plans`],
//! chosen by [`plan_for`]). Two seeded profiles ([`OperatorParams`]):
//! `skilled` (smooth, accurate, prompt) and `unskilled` (noise and tremor,
//! reaction lag, hesitation, overshoot, occasional wrong moves, early
//! grip, sloppy placement). [`OperatorStage`] is the per-observation entry
//! point the process and the in-process runner share. A real device bridge
//! publishes the same [`shared_types::OperatorInput`], so nothing
//! downstream can tell.

#![warn(missing_docs)]

pub mod device;
mod graph_stage;
pub mod hand_shape;
mod params;
pub mod persona;
pub mod pilot;
mod plan;
pub mod plans;
mod settings;
mod stage;
mod surrogate;
mod view;

pub use params::OperatorParams;
pub use persona::{PERSONAS, Persona, PersonaChoice, Style};
pub use pilot::{Pilot, PilotKind, PilotSpec};
pub use plan::{Intent, PlanContext, TaskPlan};
pub use plans::plan_for;
pub use settings::{OperatorInputSource, OperatorSettings, OperatorSkill, OperatorSpec};
pub use stage::{OperatorSetupError, OperatorStage};
pub use surrogate::{SurrogateError, SurrogateOperator};
pub use view::{PRIVILEGED, SceneView};

/// Seed of the operator's randomness for one episode: derived from the
/// episode's seed so every episode is reproducible on its own.
pub fn operator_seed(episode_seed: u64) -> u64 {
    // SplitMix64 finaliser: decorrelates the operator stream from the sim's.
    let mut z = episode_seed ^ 0x6f70_6572_6174_6f72; // "operator"
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}
