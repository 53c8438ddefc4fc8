//! A run's iceoryx2 configuration as a file, where and how the iceoryx2
//! tools read one: `config/iceoryx2.toml` under the directory they are
//! started from, in iceoryx2's own TOML layout. So `cd <run dir> && iox2
//! service list` sees the running group (its own prefix and root path),
//! and a client of another language loads the same file.

use std::path::{Path, PathBuf};

use super::{ConfigError, run_config};

/// Where the file lies under a run directory (the iceoryx2 tools' local
/// configuration path).
pub const CONFIG_FILE: &str = "config/iceoryx2.toml";

/// The configuration file could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ConfigFileError {
    /// The prefix makes no valid configuration.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// iceoryx2's configuration did not serialise.
    #[error("serialising the iceoryx2 configuration")]
    Serialize(#[source] toml::ser::Error),
    /// The file could not be written.
    #[error("writing {path}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What failed.
        #[source]
        source: std::io::Error,
    },
}

/// The configuration of the run under `prefix` ([`run_config`]) as TOML.
pub fn run_config_toml(prefix: &str) -> Result<String, ConfigFileError> {
    toml::to_string(&run_config(prefix)?).map_err(ConfigFileError::Serialize)
}

/// Writes the configuration of the run under `prefix` to
/// `dir/`[`CONFIG_FILE`]; returns the file's path.
pub fn write_run_config(prefix: &str, dir: &Path) -> Result<PathBuf, ConfigFileError> {
    let path = dir.join(CONFIG_FILE);
    let io = |source| ConfigFileError::Io {
        path: path.clone(),
        source,
    };
    let text = run_config_toml(prefix)?;
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent).map_err(io)?;
    }
    std::fs::write(&path, text).map_err(io)?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;
    use iceoryx2::config::Config;
    use iceoryx2::prelude::{FilePath, SemanticString as _};

    fn file_path(path: &std::path::Path) -> FilePath {
        FilePath::new(path.to_str().unwrap_or_default().as_bytes()).expect("a file path")
    }

    #[test]
    fn the_file_reads_back_as_the_runs_configuration() {
        let dir = tempfile::tempdir().expect("temporary directory");
        let path = write_run_config("tl_cfg_test_", dir.path()).expect("written");
        assert!(path.ends_with("config/iceoryx2.toml"));
        let loaded = Config::from_file(&file_path(&path)).expect("iceoryx2 reads it");
        assert_eq!(loaded, run_config("tl_cfg_test_").expect("config"));
        assert_eq!(loaded.global.prefix.to_string(), "tl_cfg_test_");
    }

    #[test]
    fn a_bad_prefix_writes_nothing() {
        let dir = tempfile::tempdir().expect("temporary directory");
        let long = "x".repeat(40);
        assert!(matches!(
            write_run_config(&long, dir.path()),
            Err(ConfigFileError::Config(_))
        ));
        assert!(!dir.path().join(CONFIG_FILE).exists());
    }
}
