//! The run's id, which every episode file of a run records.

/// Environment variable with the run id (set by the launcher).
pub const RUN_ID_ENV: &str = "TELEOP_RUN_ID";

/// The run's id: the launcher's (`TELEOP_RUN_ID`), else one made of the
/// time, for a recorder started by hand.
pub fn run_id_from_env() -> String {
    std::env::var(RUN_ID_ENV).unwrap_or_else(|_| {
        let now = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap_or_default();
        format!("run{:x}", now.as_millis())
    })
}
