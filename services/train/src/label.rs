//! Which action a training pair teaches in a state: the command the robot
//! executed (in an assisted episode, the blend of the operator and the
//! agent), or the action the operator asked for. Joint learning retrains
//! on assisted episodes, where the two differ; work on shared autonomy
//! for VLA policies found the executed blend the better label at high
//! assistance (issue 32, item 1).

use teleop_dataset::EpisodeRecord;

/// The action a pair teaches. With the previous command in the agent's
/// state (below 15 Hz), training would take it from the relabelled actions
/// too, so `teleop train` and `teleop learn` refuse [`Self::HumanAction`]
/// there.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum ActionLabel {
    /// The command the robot executed (the default).
    #[default]
    Command,
    /// The operator's own action (ik-blend's human action, before the
    /// blend).
    HumanAction,
}

impl ActionLabel {
    /// Its name on command lines and in messages.
    pub fn name(self) -> &'static str {
        match self {
            Self::Command => "command",
            Self::HumanAction => "human-action",
        }
    }

    /// `records` with this label in place of each row's command, so the
    /// pairs built from them teach it; returns how many rows changed.
    /// Rows whose human action was never received keep their command (the
    /// recorder marks them), as do rows of episodes recorded without human
    /// actions.
    pub fn apply(self, records: &mut [EpisodeRecord]) -> usize {
        if self == Self::Command {
            return 0;
        }
        let mut changed = 0;
        for r in records.iter_mut() {
            let dim = r.action_dim;
            if r.human_actions.len() < r.len() * dim {
                continue;
            }
            for t in 0..r.len() {
                if !r.human_action_known(t) {
                    continue;
                }
                let (from, to) = (t * dim, (t + 1) * dim);
                if r.commands[from..to] != r.human_actions[from..to] {
                    r.commands[from..to].copy_from_slice(&r.human_actions[from..to]);
                    changed += 1;
                }
            }
        }
        changed
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use teleop_dataset::{EpisodeMeta, Row};

    fn record(human: &[f32], commands: &[f32]) -> EpisodeRecord {
        let mut r = EpisodeRecord::new(EpisodeMeta::example(), 2, 1);
        for (t, (h, c)) in human.iter().zip(commands).enumerate() {
            let mut row = Row::zeros(2, 1);
            row.tick = t as u64;
            row.human_action = vec![*h];
            row.command = vec![*c];
            r.push_row(&row);
        }
        r
    }

    #[test]
    fn the_operators_action_replaces_the_executed_command_only_when_asked() {
        let mut records = vec![record(&[0.1, 0.2, 0.3], &[0.1, 0.5, 0.9])];
        assert_eq!(ActionLabel::Command.apply(&mut records), 0);
        assert_eq!(records[0].commands, [0.1, 0.5, 0.9]);
        // Two rows differ; the first (human-only) is the same already.
        assert_eq!(ActionLabel::HumanAction.apply(&mut records), 2);
        assert_eq!(records[0].commands, [0.1, 0.2, 0.3]);
    }

    #[test]
    fn a_row_whose_human_action_never_arrived_keeps_its_command() {
        let mut records = vec![record(&[0.0, 0.2], &[0.4, 0.5])];
        records[0].gaps[0] = teleop_dataset::gaps::HUMAN_ACTION;
        assert_eq!(ActionLabel::HumanAction.apply(&mut records), 1);
        assert_eq!(records[0].commands, [0.4, 0.2]);
    }
}
