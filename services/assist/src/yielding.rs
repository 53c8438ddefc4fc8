//! The agent yields to an operator who keeps pushing the wrist against
//! where the shared action takes it (`agent.yield-ticks`).
//!
//! Adaptive gamma reads how the operator's action fits the demonstrations,
//! never whether the agent knows the state it is in: on the door, in
//! states the demonstrations never visited, the agent pushed the wrist
//! into the door while the operator pulled back, and neither won. The
//! yield watches the wrist's motion alone (the fingers' many dimensions
//! would drown it): the operator's and the shared action's, each averaged
//! over about `ticks` ticks; while they point apart, gamma is scaled down
//! by `(1 + cos) / 2`, to 0 when they are opposed.

use std::ops::Range;

use shared_types::TaskId;

/// The action field whose first three values are the wrist's translation.
const WRIST_FIELD: &str = "wrist_delta";

/// The yield's state over one episode.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Yield {
    /// The wrist's translation in the action.
    wrist: Range<usize>,
    /// Weight of the newest tick in the moving averages.
    alpha: f32,
    /// The episode the averages are of.
    episode: Option<u64>,
    human: [f32; 3],
    shared: [f32; 3],
}

impl Yield {
    /// A yield over `ticks` ticks (> 0) for `task`; `None` when its action
    /// has no wrist translation (an arm's joint deltas).
    pub(crate) fn for_task(task: TaskId, ticks: u32) -> Option<Self> {
        let field = task.spec().action.iter().find(|f| f.name == WRIST_FIELD)?;
        (field.len >= 3 && ticks > 0).then(|| Self {
            wrist: field.start..field.start + 3,
            alpha: 2.0 / (ticks as f32 + 1.0),
            episode: None,
            human: [0.0; 3],
            shared: [0.0; 3],
        })
    }

    /// The factor in [0, 1] gamma is scaled by at this tick of `episode`,
    /// from the ticks before it (1 at an episode's start).
    pub(crate) fn factor(&mut self, episode: u64) -> f32 {
        if self.episode != Some(episode) {
            self.episode = Some(episode);
            self.human = [0.0; 3];
            self.shared = [0.0; 3];
            return 1.0;
        }
        let dot: f32 = (0..3).map(|i| self.human[i] * self.shared[i]).sum();
        let norms = norm(&self.human) * norm(&self.shared);
        if norms <= f32::EPSILON || !norms.is_finite() || !dot.is_finite() {
            return 1.0;
        }
        let cos = (dot / norms).clamp(-1.0, 1.0);
        if cos >= 0.0 { 1.0 } else { 1.0 + cos }
    }

    /// Takes this tick's operator action `human` and the action the agent
    /// answered `shared` into the averages (a non-finite one is skipped).
    pub(crate) fn observe(&mut self, human: &[f32], shared: &[f32]) {
        let (Some(h), Some(s)) = (
            human.get(self.wrist.clone()),
            shared.get(self.wrist.clone()),
        ) else {
            return;
        };
        if !h.iter().chain(s).all(|v| v.is_finite()) {
            return;
        }
        for i in 0..3 {
            self.human[i] += self.alpha * (h[i] - self.human[i]);
            self.shared[i] += self.alpha * (s[i] - self.shared[i]);
        }
    }
}

fn norm(v: &[f32; 3]) -> f32 {
    v.iter().map(|x| x * x).sum::<f32>().sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn action(wrist: [f32; 3]) -> Vec<f32> {
        let mut a = vec![0.5; 28];
        a[22..25].copy_from_slice(&wrist);
        a
    }

    #[test]
    fn the_agent_yields_while_the_operator_pushes_the_wrist_against_it() {
        let mut y = Yield::for_task(TaskId::HandArticulated, 10).expect("a hand task");
        assert_eq!(y.factor(3), 1.0, "nothing seen yet");
        for _ in 0..30 {
            y.observe(&action([0.0, 0.0, -1.0]), &action([0.0, 0.0, 1.0]));
        }
        assert!(y.factor(3) < 0.05, "opposed: {}", y.factor(3));
        // Along with the operator (the fingers, all alike, do not count).
        for _ in 0..30 {
            y.observe(&action([1.0, 0.0, 0.0]), &action([1.0, 0.2, 0.0]));
        }
        assert_eq!(y.factor(3), 1.0);
        // A new episode starts afresh.
        for _ in 0..30 {
            y.observe(&action([0.0, 0.0, -1.0]), &action([0.0, 0.0, 1.0]));
        }
        assert_eq!(y.factor(4), 1.0);
    }

    #[test]
    fn only_a_task_that_moves_a_wrist_yields_and_bad_values_are_skipped() {
        assert!(Yield::for_task(TaskId::GripperPickPlace, 10).is_none());
        assert!(Yield::for_task(TaskId::HandArticulated, 0).is_none());
        let mut y = Yield::for_task(TaskId::HandArticulated, 10).expect("a hand task");
        y.factor(0);
        y.observe(&action([f32::NAN, 0.0, 0.0]), &action([1.0, 0.0, 0.0]));
        y.observe(&[0.0; 3], &[0.0; 3]);
        assert_eq!(y.factor(0), 1.0);
    }
}
