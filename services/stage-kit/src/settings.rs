//! What every stage's settings share: the error a range check returns.
//!
//! Each stage owns its settings type (its TOML section, defaults and range
//! checks); `teleop-profile` composes them into the whole run's profile.

/// A setting has a value outside its range.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("invalid profile field `{field}`: {reason}")]
pub struct InvalidSetting {
    /// Dotted path of the field, as written in the TOML (`clock.rate-hz`).
    pub field: &'static str,
    /// What is wrong and what is allowed.
    pub reason: String,
}

impl InvalidSetting {
    /// The error for `field`, saying `reason`.
    pub fn new(field: &'static str, reason: impl Into<String>) -> Self {
        Self {
            field,
            reason: reason.into(),
        }
    }
}

/// Checks that `value` is finite and inside `range` (inclusive).
pub fn check_range(
    field: &'static str,
    value: f64,
    range: std::ops::RangeInclusive<f64>,
) -> Result<(), InvalidSetting> {
    if value.is_finite() && range.contains(&value) {
        Ok(())
    } else {
        Err(InvalidSetting::new(
            field,
            format!("{value} is outside [{}, {}]", range.start(), range.end()),
        ))
    }
}
