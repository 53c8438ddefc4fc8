//! Skilled operators who are not the demonstrator: personas with their own
//! valid ways of doing a task.
//!
//! The demonstrator is the task plan as written: its waypoints, its speed.
//! A persona keeps the plan's phases (what must be done) and changes how:
//! the approach (from which side, how high), the grasp and place points
//! within what succeeds, the carry height (the path's shape), the speed
//! profile of its hand, pauses at phase changes and small corrections.
//! Demonstrations for training come from the training personas; an
//! evaluation uses the held-out ones, so the intent the agent is measured
//! against is not the one it learned from.
//!
//! | persona | set | hand | approach | grasp / place | path and rhythm |
//! |---|---|---|---|---|---|
//! | ada | training | slow (0.18 m/s), critically damped | 4 cm higher, from +y | +3 mm x / on the centre | carries 3 cm higher, pauses at each phase change |
//! | ben | training | brisk (0.32 m/s), slightly underdamped | 2 cm lower, from -x | +3 mm y / 1 cm toward +x | carries 2 cm lower, no pauses |
//! | cai | training | medium (0.22 m/s), overdamped | from +x, -y (diagonal) | -3 mm x, -2 mm y / 1.5 cm toward +x | small corrections on the way |
//! | dee | held out | quick (0.28 m/s), soft (5 rad/s) | 2 cm higher, from -y | +2 mm x, -3 mm y / -1.5 cm x, +1 cm y | short pauses, small corrections |
//! | eli | held out | measured (0.20 m/s), 7 rad/s, slightly underdamped | 2 cm lower, from -x, +y | -2 mm x, +2 mm y / -1.5 cm y | carries 5 cm higher |
//!
//! Offsets are in the robot's base frame; the plans apply them where the
//! task has such a point (the hand's side grasps keep their approach
//! direction and take the grasp offset and the rhythm only).

use crate::{OperatorParams, OperatorSkill};

/// How a persona does a task, on top of the plan's waypoints (m, s).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Style {
    /// Added to the height of the approach point above what is grasped.
    pub approach_height: f64,
    /// Horizontal offset of the approach point: the side it comes from.
    pub approach_offset: [f64; 2],
    /// Bias of the grasp point (the aim), within what succeeds.
    pub grasp_offset: [f64; 3],
    /// Bias of the place point over the target.
    pub place_offset: [f64; 2],
    /// Added to the carry height.
    pub carry_height: f64,
    /// At each phase change: the probability of a pause, and its length.
    pub pause: (f64, f64),
}

/// A skilled operator: its name, which set it belongs to, and how it
/// moves and does the task.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Persona {
    /// Its name (profile files, tables).
    pub name: &'static str,
    /// Whether its demonstrations may train (else it is held out for
    /// evaluations).
    pub training: bool,
    /// Its hand and its errors (the skilled profile's, with its speed
    /// profile and corrections).
    pub params: OperatorParams,
    /// How it does the task.
    pub style: Style,
}

/// The skilled profile with a speed profile and corrections of its own.
const fn skilled_moving(
    max_speed: f64,
    natural_frequency: f64,
    damping_ratio: f64,
    corrections: (f64, f64, f64),
) -> OperatorParams {
    let mut p = OperatorParams::SKILLED;
    p.max_speed = max_speed;
    p.natural_frequency = natural_frequency;
    p.damping_ratio = damping_ratio;
    p.wrong_move = corrections;
    p
}

/// Small corrections: a few times a minute a 0.3 s move of 3 cm/s off the
/// line, corrected after.
const CORRECTIONS: (f64, f64, f64) = (0.1, 0.3, 0.03);

/// Every persona, the training ones first.
pub const PERSONAS: [Persona; 5] = [
    Persona {
        name: "ada",
        training: true,
        params: skilled_moving(0.18, 6.0, 1.0, (0.0, 0.0, 0.0)),
        style: Style {
            approach_height: 0.04,
            approach_offset: [0.0, 0.03],
            grasp_offset: [0.003, 0.0, 0.0],
            place_offset: [0.0, 0.0],
            carry_height: 0.03,
            pause: (0.6, 0.4),
        },
    },
    Persona {
        name: "ben",
        training: true,
        params: skilled_moving(0.32, 8.0, 0.8, (0.0, 0.0, 0.0)),
        style: Style {
            approach_height: -0.02,
            approach_offset: [-0.03, 0.0],
            grasp_offset: [0.0, 0.003, 0.0],
            place_offset: [0.01, 0.0],
            carry_height: -0.02,
            pause: (0.0, 0.0),
        },
    },
    Persona {
        name: "cai",
        training: true,
        params: skilled_moving(0.22, 6.0, 1.3, CORRECTIONS),
        style: Style {
            approach_height: 0.0,
            approach_offset: [0.025, -0.025],
            grasp_offset: [-0.003, -0.002, 0.0],
            place_offset: [0.015, 0.0],
            carry_height: 0.0,
            pause: (0.0, 0.0),
        },
    },
    Persona {
        name: "dee",
        training: false,
        params: skilled_moving(0.28, 5.0, 1.0, CORRECTIONS),
        style: Style {
            approach_height: 0.02,
            approach_offset: [0.0, -0.03],
            grasp_offset: [0.002, -0.003, 0.0],
            place_offset: [-0.015, 0.01],
            carry_height: 0.0,
            pause: (0.3, 0.25),
        },
    },
    Persona {
        name: "eli",
        training: false,
        params: skilled_moving(0.20, 7.0, 0.85, (0.0, 0.0, 0.0)),
        style: Style {
            approach_height: -0.02,
            approach_offset: [-0.02, 0.02],
            grasp_offset: [-0.002, 0.002, 0.0],
            place_offset: [0.0, -0.015],
            carry_height: 0.05,
            pause: (0.0, 0.0),
        },
    },
];

/// Who the surrogate is: the demonstrator (the plan as written), one
/// persona, or one drawn per episode from a set.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PersonaChoice {
    /// The task plan as written, the profile's own speed.
    #[default]
    Demonstrator,
    /// This persona every episode.
    One(&'static str),
    /// A training persona per episode, drawn from the episode's seed:
    /// multimodal demonstrations.
    Training,
    /// A held-out persona per episode, drawn from the episode's seed.
    HeldOut,
}

impl PersonaChoice {
    /// Its name in profile files and command lines.
    pub fn name(self) -> &'static str {
        match self {
            PersonaChoice::Demonstrator => "demonstrator",
            PersonaChoice::One(name) => name,
            PersonaChoice::Training => "training",
            PersonaChoice::HeldOut => "held-out",
        }
    }

    /// The choice named `name`: `demonstrator`, `training`, `held-out` or
    /// a persona's name.
    pub fn parse(name: &str) -> Result<Self, String> {
        match name {
            "demonstrator" => Ok(PersonaChoice::Demonstrator),
            "training" => Ok(PersonaChoice::Training),
            "held-out" => Ok(PersonaChoice::HeldOut),
            _ => PERSONAS
                .iter()
                .find(|p| p.name == name)
                .map(|p| PersonaChoice::One(p.name))
                .ok_or_else(|| {
                    let names: Vec<&str> = PERSONAS.iter().map(|p| p.name).collect();
                    format!(
                        "unknown persona {name:?} (demonstrator, training, held-out, {})",
                        names.join(", ")
                    )
                }),
        }
    }

    /// The persona of the episode of seed `episode_seed` (None: the
    /// demonstrator).
    pub fn for_episode(self, episode_seed: u64) -> Option<&'static Persona> {
        let from = |training: bool| {
            let set: Vec<&'static Persona> =
                PERSONAS.iter().filter(|p| p.training == training).collect();
            // splitmix64's finaliser: the seed's bits spread, then a pick.
            let mut z = episode_seed ^ 0x7065_7273_6f6e_6121;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            z ^= z >> 31;
            set[(z % set.len() as u64) as usize]
        };
        match self {
            PersonaChoice::Demonstrator => None,
            PersonaChoice::One(name) => PERSONAS.iter().find(|p| p.name == name),
            PersonaChoice::Training => Some(from(true)),
            PersonaChoice::HeldOut => Some(from(false)),
        }
    }
}

/// The motion and errors, and the style, of an operator of `skill` who is
/// `persona` (None: the demonstrator): a skilled persona moves as its own;
/// an unskilled one keeps the unskilled profile's errors and takes the
/// persona's way of doing the task.
pub fn operator_of(skill: OperatorSkill, persona: Option<&Persona>) -> (OperatorParams, Style) {
    match (skill, persona) {
        (_, None) => (OperatorParams::for_skill(skill), Style::default()),
        (OperatorSkill::Skilled, Some(p)) => (p.params, p.style),
        (OperatorSkill::Unskilled, Some(p)) => (OperatorParams::for_skill(skill), p.style),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_name_parses_and_the_sets_are_disjoint_and_drawn_from() {
        for p in PERSONAS {
            assert_eq!(PersonaChoice::parse(p.name), Ok(PersonaChoice::One(p.name)));
        }
        for c in [
            PersonaChoice::Demonstrator,
            PersonaChoice::Training,
            PersonaChoice::HeldOut,
        ] {
            assert_eq!(PersonaChoice::parse(c.name()), Ok(c));
        }
        assert!(PersonaChoice::parse("zed").is_err());
        assert!(PERSONAS.iter().filter(|p| p.training).count() >= 3);
        assert!(PERSONAS.iter().filter(|p| !p.training).count() >= 2);
        let drawn = |c: PersonaChoice| -> std::collections::BTreeSet<&str> {
            (0..200u64)
                .filter_map(|s| c.for_episode(s.wrapping_mul(0x9e37_79b9_7f4a_7c15)))
                .map(|p| p.name)
                .collect()
        };
        assert_eq!(drawn(PersonaChoice::Training), ["ada", "ben", "cai"].into());
        assert_eq!(drawn(PersonaChoice::HeldOut), ["dee", "eli"].into());
        assert_eq!(PersonaChoice::Demonstrator.for_episode(3), None);
        assert_eq!(
            PersonaChoice::HeldOut.for_episode(11),
            PersonaChoice::HeldOut.for_episode(11)
        );
    }

    #[test]
    fn a_skilled_persona_moves_as_its_own_an_unskilled_one_errs_as_the_unskilled() {
        let ben = &PERSONAS[1];
        let (p, s) = operator_of(OperatorSkill::Skilled, Some(ben));
        assert_eq!((p.max_speed, s), (0.32, ben.style));
        let (p, s) = operator_of(OperatorSkill::Unskilled, Some(ben));
        assert_eq!(p, OperatorParams::for_skill(OperatorSkill::Unskilled));
        assert_eq!(s, ben.style);
        assert_eq!(
            operator_of(OperatorSkill::Skilled, None),
            (OperatorParams::SKILLED, Style::default())
        );
    }
}
