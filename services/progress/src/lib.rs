//! Progress of a long job (training epochs, collected episodes, evaluated
//! episodes): on a terminal, an indicatif bar on stderr with the count,
//! the rate and the time left; elsewhere (a log, CI, a pipe) a plain line
//! at most every tenth of the way or every 10 s, so logs stay short.

use std::io::IsTerminal;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressStyle};

/// How often a plain line is printed at most, besides every tenth.
const PLAIN_EVERY: Duration = Duration::from_secs(10);

/// The progress of one job of `total` steps.
#[derive(Debug)]
pub struct Progress {
    what: String,
    unit: &'static str,
    total: u64,
    done: u64,
    started: Instant,
    bar: Option<ProgressBar>,
    last_line: Instant,
    last_tenth: u64,
    message: String,
}

impl Progress {
    /// A job `what` of `total` steps called `unit` ("epochs", "episodes"),
    /// drawn as a bar when stderr is a terminal.
    pub fn new(what: &str, total: u64, unit: &'static str) -> Self {
        Self::with_terminal(what, total, unit, std::io::stderr().is_terminal())
    }

    /// As [`Self::new`], with the choice of bar or plain lines made.
    pub fn with_terminal(what: &str, total: u64, unit: &'static str, terminal: bool) -> Self {
        let bar = terminal.then(|| {
            let bar = ProgressBar::new(total);
            // The template is a constant: it parses.
            if let Ok(style) = ProgressStyle::with_template(
                "{prefix} [{bar:30}] {pos}/{len} {unit} ({per_sec}, {eta} left) {msg}",
            ) {
                bar.set_style(
                    style
                        .with_key(
                            "unit",
                            move |_: &indicatif::ProgressState, w: &mut dyn std::fmt::Write| {
                                let _ = w.write_str(unit);
                            },
                        )
                        .progress_chars("=> "),
                );
            }
            bar.set_prefix(what.to_owned());
            bar
        });
        let now = Instant::now();
        Self {
            what: what.to_owned(),
            unit,
            total,
            done: 0,
            started: now,
            bar,
            last_line: now,
            last_tenth: 0,
            message: String::new(),
        }
    }

    /// `n` more steps are done; `message` says how it goes (a loss, a
    /// success rate).
    pub fn advance(&mut self, n: u64, message: impl Into<String>) {
        self.done += n;
        self.message = message.into();
        match &self.bar {
            Some(bar) => {
                bar.set_message(self.message.clone());
                bar.inc(n);
            }
            None => {
                let tenth = (self.done * 10).checked_div(self.total).unwrap_or(0);
                if tenth > self.last_tenth || self.last_line.elapsed() >= PLAIN_EVERY {
                    self.last_tenth = tenth;
                    self.last_line = Instant::now();
                    eprintln!("{}", self.line());
                }
            }
        }
    }

    /// The plain line: count, rate, time left and the message.
    pub fn line(&self) -> String {
        let elapsed = self.started.elapsed().as_secs_f64();
        let rate = if elapsed > 0.0 {
            self.done as f64 / elapsed
        } else {
            0.0
        };
        let left = if rate > 0.0 && self.total > self.done {
            format!(", {:.0} s left", (self.total - self.done) as f64 / rate)
        } else {
            String::new()
        };
        let message = if self.message.is_empty() {
            String::new()
        } else {
            format!("  {}", self.message)
        };
        format!(
            "  {} {}/{} {} ({rate:.2}/s{left}){message}",
            self.what, self.done, self.total, self.unit
        )
    }

    /// Prints `line` above the bar (or as a plain line).
    pub fn say(&self, line: &str) {
        match &self.bar {
            Some(bar) => bar.println(line),
            None => eprintln!("{line}"),
        }
    }

    /// Steps done so far.
    pub fn done(&self) -> u64 {
        self.done
    }

    /// Ends the job: the bar is cleared, or the last plain line printed
    /// when the last one was not at the end.
    pub fn finish(self) {
        match &self.bar {
            Some(bar) => bar.finish_and_clear(),
            None if self.last_tenth < 10 => eprintln!("{}", self.line()),
            None => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plain_lines_say_count_rate_and_message() {
        let mut p = Progress::with_terminal("training", 20, "epochs", false);
        for _ in 0..5 {
            p.advance(1, "loss 0.25");
        }
        assert_eq!(p.done(), 5);
        let line = p.line();
        assert!(line.starts_with("  training 5/20 epochs ("), "{line}");
        assert!(line.contains("/s") && line.ends_with("loss 0.25"), "{line}");
        // A tenth printed once: the next line waits for the next tenth.
        assert_eq!(p.last_tenth, 2);
        p.finish();
    }
}
