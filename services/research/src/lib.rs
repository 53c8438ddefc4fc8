//! The research jobs over the process group: `teleop learn` (the paper's
//! human-agent joint learning, round by round) and `teleop report` (the
//! paper's experiments as resumable jobs over files, written up as
//! markdown with figures). Apart from the supervisor (`teleop-launcher`),
//! which they drive through [`teleop_launcher::launch_profile`].

#![warn(missing_docs)]

pub mod learn;
pub mod report;
