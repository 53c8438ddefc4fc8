//! Generates the Python client's ctypes mirrors of the wire contract,
//! `clients/python/teleop_client/messages.py`, from shared-types.
//!
//! The build script reads shared-types' source (`build/`: every
//! `#[repr(C)]` struct with its fields, every wire enum, every public
//! constant) and emits it as Rust code whose sizes, offsets, field type
//! names and values the compiler fills in (`offset_of!`, `size_of`,
//! `type_name`, casts), so a misread name does not build. [`Contract::new`]
//! then checks that the parsed field types are the compiler's and lay out
//! as the compiler laid them out, and that every service of the graph
//! (`shared_types::graph`) has its message; [`generate`] writes the module,
//! which checks its ctypes layouts against Rust's again at import.
//!
//! ```
//! let python = teleop_py_mirrors::generate().expect("the contract holds");
//! assert!(python.contains("class Observation(Message):"));
//! assert!(python.contains("\"teleop.Observation.v1\""));
//! ```

#![warn(missing_docs)]

pub mod contract;
pub mod docs;
pub mod model;
pub mod render;
pub mod run_layout;

use std::path::PathBuf;

pub use contract::{Contract, ContractError};
pub use render::REGENERATE;
pub use run_layout::RunLayoutError;

/// Where the module lies in the workspace.
pub const OUTPUT: &str = "clients/python/teleop_client/messages.py";

/// The workspace root (two levels above this crate).
pub fn workspace_root() -> PathBuf {
    let crate_dir = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    crate_dir
        .parent()
        .and_then(|tools| tools.parent())
        .map(PathBuf::from)
        .unwrap_or(crate_dir)
}

/// The default output file: [`OUTPUT`] under the workspace root.
pub fn default_output() -> PathBuf {
    workspace_root().join(OUTPUT)
}

/// Why the mirrors cannot be generated.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum GenerateError {
    /// shared-types is not what the mirrors can describe.
    #[error(transparent)]
    Contract(#[from] ContractError),
    /// The runtime's run layout cannot be described.
    #[error(transparent)]
    RunLayout(#[from] RunLayoutError),
}

/// The text of `messages.py` for shared-types as built.
pub fn generate() -> Result<String, GenerateError> {
    let contract = Contract::new(model::shared_types())?;
    Ok(render::module(&contract, &run_layout::section()?))
}
