//! The edge of every binary: how a failure reaches the person who ran it.

use std::process::ExitCode;

/// An error and its causes on one line, `: ` between them, leaving out a
/// cause whose text the line already ends with (many errors print their
/// source in their own message).
pub fn one_line(e: &anyhow::Error) -> String {
    let mut line = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if line.is_empty() {
            line = text;
        } else if !line.ends_with(&text) {
            line.push_str(": ");
            line.push_str(&text);
        }
    }
    line
}

/// Ends a `main` with `result`: on failure the error on one line on stderr
/// ([`one_line`], after `error: `), never a backtrace (whatever
/// `RUST_BACKTRACE` says: a backtrace is for bugs, not for a wrong path),
/// and exit status 1.
pub fn exit_code(result: anyhow::Result<()>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", one_line(&e));
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, thiserror::Error)]
    #[error("cannot read profile p.toml: {source}")]
    struct Inner {
        source: std::io::Error,
    }

    #[test]
    fn causes_join_once() {
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "no such file");
        let e = anyhow::Error::new(Inner { source: io }).context("starting the clock");
        assert_eq!(
            one_line(&e),
            "starting the clock: cannot read profile p.toml: no such file"
        );
    }
}
