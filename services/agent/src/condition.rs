//! The state the diffusion network is conditioned on, built from one
//! observation: the observation itself, then the agent's own features
//! ([`AgentMeta::relative_positions`]: differences of two 3-vectors of the
//! observation), then the previous command ([`AgentMeta::previous_action`]).
//!
//! Training ([`append_relative_positions`]) and sampling ([`Condition`])
//! build it with the same function. The agent learns from recorded runs
//! where the previous command is the one executed a tick before, zeros at
//! a run's start. At run time ik-blend sends the command of the tick
//! before with each request (`AssistRequest::previous_command`); without
//! one (an episode's first tick, a tick without a command) the input gets
//! zeros, as in training.

use crate::AgentMeta;

/// A relative position the agent reads: the observation's 3-vector at
/// `to` minus the one at `from` (offsets into the observation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct RelativePosition {
    /// Offset of the 3-vector subtracted from.
    pub to: usize,
    /// Offset of the 3-vector subtracted.
    pub from: usize,
}

impl RelativePosition {
    /// Whether both 3-vectors lie inside an observation of `dim` values.
    pub fn fits(&self, dim: usize) -> bool {
        self.to.checked_add(3).is_some_and(|e| e <= dim)
            && self.from.checked_add(3).is_some_and(|e| e <= dim)
    }
}

/// Writes `observation[to] - observation[from]` for each of `features`
/// into `out` (3 values each). Both slices must fit
/// ([`RelativePosition::fits`], `out.len() == 3 * features.len()`).
pub fn write_relative_positions(
    observation: &[f32],
    features: &[RelativePosition],
    out: &mut [f32],
) {
    for (f, o) in features.iter().zip(out.chunks_exact_mut(3)) {
        for k in 0..3 {
            o[k] = observation[f.to + k] - observation[f.from + k];
        }
    }
}

/// Appends [`write_relative_positions`] of `observation` to `out`.
pub fn append_relative_positions(
    observation: &[f32],
    features: &[RelativePosition],
    out: &mut Vec<f32>,
) {
    let start = out.len();
    out.resize(start + 3 * features.len(), 0.0);
    write_relative_positions(observation, features, &mut out[start..]);
}

/// A buffer for the network's state `[s, features, a_prev]`, so building
/// it allocates nothing.
#[derive(Debug, Clone)]
pub struct Condition {
    previous: bool,
    state_dim: usize,
    relative: Vec<RelativePosition>,
    input: Vec<f32>,
}

impl Condition {
    /// The buffer for `meta`'s agent (a pass-through for one that reads
    /// the observation alone).
    pub fn for_agent(meta: &AgentMeta) -> Self {
        Self {
            previous: meta.previous_action,
            state_dim: meta.state_dim,
            relative: meta.relative_positions.clone(),
            input: vec![0.0; meta.condition_dim()],
        }
    }

    /// The network's state for the observation `state` and the command of
    /// the tick before (`None`: zeros; ignored by an agent not conditioned
    /// on it): `state` itself for an agent that reads the observation
    /// alone. `None` when a length is wrong or the previous command is not
    /// finite.
    pub fn input<'a>(
        &'a mut self,
        state: &'a [f32],
        previous: Option<&[f32]>,
    ) -> Option<&'a [f32]> {
        if !self.previous && self.relative.is_empty() {
            return Some(state);
        }
        if state.len() != self.state_dim {
            return None;
        }
        let features = 3 * self.relative.len();
        let (s, rest) = self.input.split_at_mut(self.state_dim);
        let (rel, slot) = rest.split_at_mut(features);
        s.copy_from_slice(state);
        write_relative_positions(state, &self.relative, rel);
        if self.previous {
            match previous {
                Some(p) if p.len() == slot.len() && p.iter().all(|v| v.is_finite()) => {
                    slot.copy_from_slice(p)
                }
                Some(_) => return None,
                None => slot.fill(0.0),
            }
        }
        Some(&self.input)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::TrainingSummary;

    fn meta(previous_action: bool, relative_positions: Vec<RelativePosition>) -> AgentMeta {
        AgentMeta {
            task: "t".into(),
            state_dim: 6,
            action_dim: 3,
            hidden: 8,
            steps: 4,
            beta_min: 1e-4,
            beta_max: 0.1,
            noise_ratio: 0.0,
            training: TrainingSummary::default(),
            horizon: 1,
            previous_action,
            relative_positions,
        }
    }

    const S: [f32; 6] = [1.0, 2.0, 3.0, 0.5, 0.5, 0.5];

    #[test]
    fn an_unconditioned_agent_gets_the_observation() {
        let mut p = Condition::for_agent(&meta(false, vec![]));
        assert_eq!(p.input(&S, Some(&[9.0])), Some(&S[..]));
    }

    #[test]
    fn the_previous_command_follows_the_observation_or_zeros() {
        let mut p = Condition::for_agent(&meta(true, vec![]));
        assert_eq!(
            p.input(&S, Some(&[0.1, 0.2, 0.3])).unwrap(),
            &[1.0, 2.0, 3.0, 0.5, 0.5, 0.5, 0.1, 0.2, 0.3]
        );
        assert_eq!(
            p.input(&S, None).unwrap(),
            &[1.0, 2.0, 3.0, 0.5, 0.5, 0.5, 0.0, 0.0, 0.0]
        );
        // Wrong lengths and non-finite commands are refused.
        assert!(p.input(&[1.0], None).is_none());
        assert!(p.input(&S, Some(&[1.0])).is_none());
        assert!(p.input(&S, Some(&[0.0, f32::NAN, 0.0])).is_none());
    }

    #[test]
    fn relative_positions_come_between_the_observation_and_the_previous_command() {
        let rel = vec![RelativePosition { to: 0, from: 3 }];
        let mut p = Condition::for_agent(&meta(true, rel.clone()));
        let with = p.input(&S, Some(&[0.1, 0.2, 0.3])).unwrap().to_vec();
        assert_eq!(
            with,
            [1.0, 2.0, 3.0, 0.5, 0.5, 0.5, 0.5, 1.5, 2.5, 0.1, 0.2, 0.3]
        );
        // Training builds the same features with the same function.
        let mut trained = S.to_vec();
        append_relative_positions(&S, &rel, &mut trained);
        assert_eq!(&with[..9], &trained[..]);
        // Without the previous command, the features end the state.
        let mut q = Condition::for_agent(&meta(false, rel));
        assert_eq!(
            q.input(&S, Some(&[7.0])).unwrap(),
            &[1.0, 2.0, 3.0, 0.5, 0.5, 0.5, 0.5, 1.5, 2.5]
        );
        assert!(q.input(&S[..5], None).is_none());
    }
}
