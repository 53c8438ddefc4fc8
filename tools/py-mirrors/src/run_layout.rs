//! How a client finds a run's iceoryx2 configuration, as the runtime lays
//! it out (`teleop_runtime::ipc`): the file under a run directory, the
//! environment variable and limits of a prefix, and the root path a prefix
//! gives.

use iceoryx2::prelude::SemanticString as _;
use teleop_runtime::ipc;

use crate::docs::docstring;
use crate::render::py_str;

/// A prefix only used to read the root-path layout off [`ipc::run_config`].
const PROBE: &str = "tlpyprobe_";

/// The run layout cannot be described to a client.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RunLayoutError {
    /// The runtime makes no configuration of a plain prefix.
    #[error("the runtime makes no configuration for prefix {PROBE:?}: {0}")]
    Config(String),
    /// The root path does not follow from the prefix.
    #[error("the runtime's root path for prefix {PROBE:?} is {0:?}, which does not name it once")]
    RootPath(String),
}

/// The Python section with the run layout.
pub fn section() -> Result<String, RunLayoutError> {
    let config = ipc::run_config(PROBE).map_err(|e| RunLayoutError::Config(e.to_string()))?;
    let root = String::from_utf8_lossy(config.global.root_path().as_bytes()).into_owned();
    if root.matches(PROBE).count() != 1 {
        return Err(RunLayoutError::RootPath(root));
    }
    let template = root.replace(PROBE, "{prefix}");
    let item = |name: &str, value: String, docs: &str| {
        format!("\n{name} = {value}\n{}", docstring(docs, 0))
    };
    Ok([
        "\n\n# How a run's iceoryx2 configuration is found (teleop_runtime::ipc).\n".to_owned(),
        item(
            "RUN_CONFIG_FILE",
            py_str(ipc::CONFIG_FILE),
            "Where a run directory holds the run's iceoryx2 configuration.",
        ),
        item(
            "PREFIX_ENV",
            py_str(ipc::PREFIX_ENV),
            "The environment variable that names a run's iceoryx2 prefix.",
        ),
        item(
            "DEFAULT_PREFIX",
            py_str(ipc::DEFAULT_PREFIX),
            "The prefix of a process started without it.",
        ),
        item(
            "MAX_PREFIX_LEN",
            ipc::MAX_PREFIX_LEN.to_string(),
            "The longest prefix whose event sockets fit a Unix socket path.",
        ),
        item(
            "ROOT_PATH_TEMPLATE",
            py_str(&template),
            "The root path of the run with prefix `prefix` (`.format(prefix=...)`).",
        ),
    ]
    .concat())
}
