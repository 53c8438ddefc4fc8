//! The previous command an agent with [`AgentMeta::previous_action`] is
//! conditioned on, kept by whoever calls the sampler (the assist stage)
//! between an episode's ticks.
//!
//! The agent learns from recorded runs where the previous command is
//! the one executed a tick before (zeros at a run's start). At run time
//! the caller records what it answered; when the ticks are not
//! consecutive (a tick without a request, e.g. at gamma 0, or a new
//! episode) it uses the fallback it is given instead: the operator's
//! action of this tick in shared control (the best guess of the motion
//! so far), zeros for the agent alone.

use crate::AgentMeta;

/// The sampler input `[s, a_prev]` and what it was built from.
#[derive(Debug, Clone)]
pub struct PreviousCommand {
    enabled: bool,
    state_dim: usize,
    input: Vec<f32>,
    /// `(episode, tick)` of the recorded command.
    recorded: Option<(u64, u64)>,
}

impl PreviousCommand {
    /// Memory for `meta`'s agent (a no-op for one not conditioned on the
    /// previous command).
    pub fn for_agent(meta: &AgentMeta) -> Self {
        Self {
            enabled: meta.previous_action,
            state_dim: meta.state_dim,
            input: vec![0.0; meta.condition_dim()],
            recorded: None,
        }
    }

    /// The sampler's state for the observation `state` at `tick` of
    /// `episode`: `state` itself, or `state` followed by the command
    /// recorded for the tick before (else `fallback`). `None` when
    /// `state` or `fallback` has the wrong length.
    pub fn input<'a>(
        &'a mut self,
        state: &'a [f32],
        episode: u64,
        tick: u64,
        fallback: Option<&[f32]>,
    ) -> Option<&'a [f32]> {
        if !self.enabled {
            return Some(state);
        }
        if state.len() != self.state_dim {
            return None;
        }
        let follows = tick
            .checked_sub(1)
            .is_some_and(|before| self.recorded == Some((episode, before)));
        let (s, previous) = self.input.split_at_mut(self.state_dim);
        s.copy_from_slice(state);
        if !follows {
            self.recorded = None;
            match fallback {
                Some(f) if f.len() == previous.len() => previous.copy_from_slice(f),
                Some(_) => return None,
                None => previous.fill(0.0),
            }
        }
        Some(&self.input)
    }

    /// Records `command`, the answer to `tick` of `episode`, for the next
    /// tick (ignored unless it has the action's length).
    pub fn record(&mut self, episode: u64, tick: u64, command: &[f32]) {
        if !self.enabled {
            return;
        }
        let previous = &mut self.input[self.state_dim..];
        if command.len() == previous.len() {
            previous.copy_from_slice(command);
            self.recorded = Some((episode, tick));
        } else {
            self.recorded = None;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::TrainingSummary;

    fn meta(previous_action: bool) -> AgentMeta {
        AgentMeta {
            task: "t".into(),
            state_dim: 2,
            action_dim: 3,
            hidden: 8,
            steps: 4,
            beta_min: 1e-4,
            beta_max: 0.1,
            noise_ratio: 0.0,
            training: TrainingSummary::default(),
            horizon: 1,
            previous_action,
        }
    }

    #[test]
    fn an_unconditioned_agent_gets_the_observation() {
        let mut p = PreviousCommand::for_agent(&meta(false));
        let s = [1.0, 2.0];
        assert_eq!(p.input(&s, 0, 5, None), Some(&s[..]));
    }

    #[test]
    fn the_recorded_command_follows_only_the_next_tick_of_its_episode() {
        let mut p = PreviousCommand::for_agent(&meta(true));
        let s = [1.0, 2.0];
        let human = [0.5, 0.5, 0.5];
        // Nothing recorded: the fallback, or zeros.
        assert_eq!(
            p.input(&s, 0, 0, Some(&human)).unwrap(),
            &[1.0, 2.0, 0.5, 0.5, 0.5]
        );
        assert_eq!(p.input(&s, 0, 0, None).unwrap(), &[1.0, 2.0, 0.0, 0.0, 0.0]);
        p.record(0, 7, &[0.1, 0.2, 0.3]);
        assert_eq!(
            p.input(&s, 0, 8, Some(&human)).unwrap(),
            &[1.0, 2.0, 0.1, 0.2, 0.3]
        );
        // A skipped tick or another episode: the fallback.
        assert_eq!(
            p.input(&s, 0, 9, Some(&human)).unwrap(),
            &[1.0, 2.0, 0.5, 0.5, 0.5]
        );
        p.record(0, 7, &[0.1, 0.2, 0.3]);
        assert_eq!(p.input(&s, 1, 8, None).unwrap(), &[1.0, 2.0, 0.0, 0.0, 0.0]);
        // Wrong lengths are refused.
        assert!(p.input(&[1.0], 0, 8, None).is_none());
        assert!(p.input(&s, 0, 8, Some(&[1.0])).is_none());
    }
}
