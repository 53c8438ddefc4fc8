//! Where a restarted service picks up: the launcher passes what the group
//! has done so far (`--resume tick=..,episode=..,completed=..[,lost=..]`),
//! so tick numbers keep rising, episode numbers are never reused and the
//! episode budget counts what was already run.

use core::fmt;
use core::str::FromStr;

/// The group's progress when a service is (re)started. The default is a
/// fresh run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Resume {
    /// The first tick number the clock emits.
    pub next_tick: u64,
    /// The number of the first episode the driver starts.
    pub next_episode: u64,
    /// Episodes that ended as succeeded or timed out (the budget counts
    /// these; aborted ones are run again under a new number).
    pub completed_episodes: u64,
    /// An episode that started but will never end (its driver died): the
    /// new driver announces it as aborted, so every stage drops it.
    pub lost_episode: Option<u64>,
    /// The group was paused on request: a replacement clock starts paused.
    pub paused: bool,
}

/// A `--resume` value could not be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "bad --resume value {value:?}: {reason} (expected tick=N,episode=N,completed=N[,lost=N][,paused])"
)]
pub struct ResumeParseError {
    value: String,
    reason: String,
}

impl Resume {
    /// Whether this is a fresh start.
    pub fn is_fresh(&self) -> bool {
        *self == Self::default()
    }
}

impl fmt::Display for Resume {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "tick={},episode={},completed={}",
            self.next_tick, self.next_episode, self.completed_episodes
        )?;
        if let Some(lost) = self.lost_episode {
            write!(f, ",lost={lost}")?;
        }
        if self.paused {
            write!(f, ",paused")?;
        }
        Ok(())
    }
}

impl FromStr for Resume {
    type Err = ResumeParseError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let err = |reason: String| ResumeParseError {
            value: s.to_owned(),
            reason,
        };
        let mut out = Resume::default();
        let mut seen = [false; 3];
        for part in s.split(',') {
            if part == "paused" {
                out.paused = true;
                continue;
            }
            let (key, value) = part
                .split_once('=')
                .ok_or_else(|| err(format!("{part:?} is not key=value")))?;
            let n: u64 = value
                .parse()
                .map_err(|_| err(format!("{key}: {value:?} is not a whole number")))?;
            match key {
                "tick" => (out.next_tick, seen[0]) = (n, true),
                "episode" => (out.next_episode, seen[1]) = (n, true),
                "completed" => (out.completed_episodes, seen[2]) = (n, true),
                "lost" => out.lost_episode = Some(n),
                other => return Err(err(format!("unknown key {other:?}"))),
            }
        }
        if seen.contains(&false) {
            return Err(err("tick, episode and completed are all required".into()));
        }
        if out.completed_episodes > out.next_episode {
            return Err(err("more episodes completed than started".into()));
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_through_its_text() {
        for r in [
            Resume::default(),
            Resume {
                next_tick: 1200,
                next_episode: 5,
                completed_episodes: 3,
                lost_episode: Some(4),
                paused: false,
            },
            Resume {
                next_tick: 7,
                next_episode: 1,
                completed_episodes: 0,
                lost_episode: None,
                paused: true,
            },
        ] {
            assert_eq!(r.to_string().parse::<Resume>(), Ok(r));
        }
    }

    #[test]
    fn bad_values_say_what_is_wrong() {
        for (text, needle) in [
            ("tick=1,episode=2", "all required"),
            ("tick=x,episode=2,completed=1", "not a whole number"),
            ("tick=1,episode=2,completed=1,speed=3", "unknown key"),
            ("tick=1,episode=2,completed=3", "more episodes completed"),
            ("tick", "not key=value"),
        ] {
            let e = text.parse::<Resume>().expect_err(text).to_string();
            assert!(e.contains(needle), "{text}: {e}");
        }
    }
}
