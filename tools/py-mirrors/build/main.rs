//! Reads shared-types' source and writes `$OUT_DIR/model.rs`: every
//! `#[repr(C)]` struct, wire enum and public constant, as Rust code that
//! takes each layout and value from the compiler (see `emit.rs`).

mod emit;
mod parse;

use std::path::{Path, PathBuf};

fn main() {
    if let Err(e) = run() {
        // A build script's failure is its panic message.
        panic!("teleop-py-mirrors: {e}");
    }
}

fn run() -> Result<(), String> {
    let manifest = std::env::var_os("CARGO_MANIFEST_DIR").ok_or("CARGO_MANIFEST_DIR unset")?;
    let src = Path::new(&manifest).join("../../shared-types/src");
    println!("cargo::rerun-if-changed={}", src.display());
    let mut files: Vec<PathBuf> = std::fs::read_dir(&src)
        .map_err(|e| format!("reading {}: {e}", src.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "rs"))
        // lib.rs only declares the modules and re-exports.
        .filter(|p| p.file_stem().is_some_and(|s| s != "lib"))
        .collect();
    // Source order is the mirrors' order: make it stable.
    files.sort();
    let mut modules = Vec::new();
    for file in &files {
        println!("cargo::rerun-if-changed={}", file.display());
        let text = std::fs::read_to_string(file)
            .map_err(|e| format!("reading {}: {e}", file.display()))?;
        let stem = file
            .file_stem()
            .and_then(|s| s.to_str())
            .ok_or_else(|| format!("{} has no UTF-8 name", file.display()))?
            .to_owned();
        let items = parse::module(&format!("shared-types/src/{stem}.rs"), &text)?;
        modules.push((stem, items));
    }
    let out = std::env::var_os("OUT_DIR").ok_or("OUT_DIR unset")?;
    let path = Path::new(&out).join("model.rs");
    std::fs::write(&path, emit::model(&modules))
        .map_err(|e| format!("writing {}: {e}", path.display()))
}
