//! The blend stage: which action becomes the command.
//!
//! The diffusion agent does the blending itself (it forward-diffuses `a_h`
//! and denoises it, seed section I.C): its reply is already the shared
//! action `a_s`. This stage only decides between `a_s` and `a_h`: at
//! gamma 0, or when the reply is missing, late or not finite, the command
//! is `a_h`.

use shared_types::CommandSource;

use crate::ACTION_DIM;

/// The chosen action and where it came from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BlendDecision {
    /// The action to make safe and send.
    pub action: [f32; ACTION_DIM],
    /// Where it came from.
    pub source: CommandSource,
}

/// Chooses between the human action and the agent's shared action; the
/// task's action is the first `action_dim` values (a task without a
/// gripper leaves the last one to the human action).
pub fn blend(
    human: &[f32; ACTION_DIM],
    action_dim: usize,
    gamma: f32,
    shared: Option<&[f32]>,
) -> BlendDecision {
    let mut action = *human;
    let source = choose(
        &human[..action_dim],
        gamma,
        shared,
        &mut action[..action_dim],
    );
    BlendDecision { action, source }
}

/// The rule of [`blend`] for an action of any length: writes into `out`
/// (as long as `human`) the shared action when gamma > 0 and `shared` is
/// as long as `human` and finite, else the human action, and says which.
pub fn choose(human: &[f32], gamma: f32, shared: Option<&[f32]>, out: &mut [f32]) -> CommandSource {
    if gamma <= 0.0 {
        out.copy_from_slice(human);
        return CommandSource::Human;
    }
    match shared {
        Some(a_s) if a_s.len() == human.len() && a_s.iter().all(|v| v.is_finite()) => {
            out.copy_from_slice(a_s);
            CommandSource::Shared
        }
        _ => {
            out.copy_from_slice(human);
            CommandSource::FallbackHuman
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gamma_zero_is_pure_human_control() {
        let a_h = [0.1; ACTION_DIM];
        let d = blend(&a_h, ACTION_DIM, 0.0, Some(&[0.5; ACTION_DIM]));
        assert_eq!((d.action, d.source), (a_h, CommandSource::Human));
    }

    #[test]
    fn a_valid_reply_is_the_command() {
        let d = blend(
            &[0.1; ACTION_DIM],
            ACTION_DIM,
            0.5,
            Some(&[0.2; ACTION_DIM]),
        );
        assert_eq!(
            (d.action, d.source),
            ([0.2; ACTION_DIM], CommandSource::Shared)
        );
    }

    #[test]
    fn a_task_without_gripper_blends_the_joints_only() {
        let d = blend(&[0.1; ACTION_DIM], 7, 0.5, Some(&[0.2; 7]));
        assert_eq!(d.source, CommandSource::Shared);
        assert_eq!(&d.action[..7], &[0.2; 7]);
        let d = blend(&[0.1; ACTION_DIM], 7, 0.5, Some(&[0.2; ACTION_DIM]));
        assert_eq!(d.source, CommandSource::FallbackHuman);
    }

    #[test]
    fn missing_wrong_sized_or_nan_replies_fall_back_to_the_human() {
        let a_h = [0.1; ACTION_DIM];
        let mut nan = [0.2; ACTION_DIM];
        nan[3] = f32::NAN;
        for shared in [None, Some(&[0.2f32; 3][..]), Some(&nan[..])] {
            let d = blend(&a_h, ACTION_DIM, 0.5, shared);
            assert_eq!((d.action, d.source), (a_h, CommandSource::FallbackHuman));
        }
    }
}
