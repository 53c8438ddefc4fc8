//! The sampler input of an agent with [`AgentMeta::previous_action`]:
//! the observation followed by the previous command.
//!
//! The agent learns from recorded runs where the previous command is the
//! one executed a tick before, zeros at a run's start. At run time ik-blend
//! sends the command of the tick before with each request
//! (`AssistRequest::previous_command`); without one (an episode's first
//! tick, a tick without a command) the input gets zeros, as in training.

use crate::AgentMeta;

/// A buffer for `[s, a_prev]`, so building it allocates nothing.
#[derive(Debug, Clone)]
pub struct PreviousCommand {
    enabled: bool,
    state_dim: usize,
    input: Vec<f32>,
}

impl PreviousCommand {
    /// The buffer for `meta`'s agent (a pass-through for one not
    /// conditioned on the previous command).
    pub fn for_agent(meta: &AgentMeta) -> Self {
        Self {
            enabled: meta.previous_action,
            state_dim: meta.state_dim,
            input: vec![0.0; meta.condition_dim()],
        }
    }

    /// The sampler's state for the observation `state` and the command of
    /// the tick before (`None`: zeros): `state` itself for an agent not
    /// conditioned on it. `None` when a length is wrong or the previous
    /// command is not finite.
    pub fn input<'a>(
        &'a mut self,
        state: &'a [f32],
        previous: Option<&[f32]>,
    ) -> Option<&'a [f32]> {
        if !self.enabled {
            return Some(state);
        }
        if state.len() != self.state_dim {
            return None;
        }
        let (s, slot) = self.input.split_at_mut(self.state_dim);
        s.copy_from_slice(state);
        match previous {
            Some(p) if p.len() == slot.len() && p.iter().all(|v| v.is_finite()) => {
                slot.copy_from_slice(p)
            }
            Some(_) => return None,
            None => slot.fill(0.0),
        }
        Some(&self.input)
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
        assert_eq!(p.input(&s, Some(&[9.0])), Some(&s[..]));
    }

    #[test]
    fn the_previous_command_follows_the_observation_or_zeros() {
        let mut p = PreviousCommand::for_agent(&meta(true));
        let s = [1.0, 2.0];
        assert_eq!(
            p.input(&s, Some(&[0.1, 0.2, 0.3])).unwrap(),
            &[1.0, 2.0, 0.1, 0.2, 0.3]
        );
        assert_eq!(p.input(&s, None).unwrap(), &[1.0, 2.0, 0.0, 0.0, 0.0]);
        // Wrong lengths and non-finite commands are refused.
        assert!(p.input(&[1.0], None).is_none());
        assert!(p.input(&s, Some(&[1.0])).is_none());
        assert!(p.input(&s, Some(&[0.0, f32::NAN, 0.0])).is_none());
    }
}
