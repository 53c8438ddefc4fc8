//! The driver: the one seam between the process group and a robot.
//!
//! As in ros2_control, a robot is one interface ([`Robot`]): reset, apply a
//! command, step one control period, read the observation. The simulation
//! (`teleop_sim::SimRobot`, with the simulator) and the hardware driver
//! (`teleop_hardware::UdpRobot`) implement it, and nothing above the seam
//! can tell them apart except the `driver` field of each observation. This
//! crate links neither rapier nor the simulator.
//!
//! [`EpisodeRunner`] owns the episode logic (seeds, starts, ends, the
//! episode budget) on top of any [`Robot`]; [`DriverStage`] adds the checks
//! of what arrives (one entry point per command and per tick), which the
//! generic process runner (`teleop_processes::runner`) and the in-process
//! runner both drive as a [`teleop_stage_kit::Stage`].

#![warn(missing_docs)]

mod episodes;
mod graph_stage;
pub mod replay_log;
mod robot;
mod scene_feed;
mod settings;
mod stage;
mod takeover;

pub use episodes::{
    Advanced, EpisodeRequest, EpisodeRunner, ResumeError, TickOutcome, episode_seed,
};
pub use replay_log::{LoggedEpisode, ReplayLog};
pub use robot::{ApplyOutcome, Rejoin, Robot, StepStatus};
pub use scene_feed::{POSES_PER_SECOND, SceneFeed};
pub use settings::{DriverSetting, DriverSettings};
pub use stage::{CommandCheck, DriverCounters, DriverStage};
