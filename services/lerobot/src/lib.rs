//! LeRobot dataset v3.0 export and import of our recorded episodes.
//!
//! [`export`] writes a dataset directory LeRobot's `LeRobotDataset` loads:
//! `meta/info.json` (the schema: every feature's dtype, shape and names,
//! fps, totals, paths), `meta/stats.json`, `meta/tasks.parquet`,
//! `meta/episodes/chunk-000/file-000.parquet` and
//! `data/chunk-000/file-000.parquet`. `observation.state` is the robot's
//! own state (an arm's joints and gripper width, a hand's joints and
//! wrist), `observation.environment_state` the task observation's scene
//! fields (objects, handles, targets: `TaskSpec::scene_fields`), so that
//! LeRobot's state-only policies (diffusion, ACT) accept the dataset;
//! `action` is the command applied, and our own columns ride along:
//! `teleop.observation` (the whole task observation `s` our agents read),
//! `teleop.human_action` (`a_h`), `teleop.command_source`, `teleop.gamma`,
//! `teleop.stamps_ns` (the stage stamps), the operator input, the phase,
//! the gaps and the tick; each episode's run, seed,
//! outcome and profile are `teleop/...` columns of the episodes table.
//! [`import`] reads such a dataset (ours, or one of another tool with our
//! task's widths) back into episode files.
//!
//! The layout follows lerobot's own writer (`lerobot/datasets/utils.py`,
//! `dataset_metadata.py`): vectors are fixed-size float32 lists, the data
//! file carries the `huggingface` features metadata and the tasks table the
//! `pandas` index metadata. No images or videos: our observations are
//! state vectors.

#![warn(missing_docs)]

pub mod columns;
pub mod export;
pub mod features;
pub mod import;
pub mod layout;
pub mod stats;

pub use export::{ExportError, ExportOptions, ExportSummary, export};
pub use import::{ImportError, ImportOptions, ImportSummary, import};
