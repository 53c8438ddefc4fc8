//! The graph as the README's table, made from [`crate::graph`] so the
//! documentation cannot drift from what the processes open
//! (`shared-types/tests/readme_graph.rs` fails when the README's copy is
//! stale, and rewrites it with `TELEOP_BLESS=1`).

use core::fmt::Write as _;

use crate::graph::{Flow, ServiceId, Subscription};

/// The markdown table: one row per service (its iceoryx2 name, message
/// type, publishers and subscribers with their buffer depth, whether the
/// message wakes them, when they act on it and the history they take).
pub fn markdown_table() -> String {
    let mut out = String::from(
        "| service | message | publisher | subscribers (buffer depth; wakes it; when it acts) |\n|---|---|---|---|\n",
    );
    for id in ServiceId::ALL {
        let spec = id.spec();
        let mut publishers = spec.publisher.name().to_owned();
        for co in spec.co_publishers {
            publishers.push_str(", ");
            publishers.push_str(co.name());
        }
        if !spec.notifies {
            publishers.push_str(" (no wake-ups: read when polled)");
        }
        let subscribers: Vec<String> = spec.subscribers.iter().map(subscriber).collect();
        let _ = writeln!(
            out,
            "| `{}` | {} | {publishers} | {} |",
            spec.name,
            message_name(spec.type_name),
            subscribers.join(", ")
        );
    }
    out
}

/// `teleop.Tick.v1` -> `Tick` (v1), the type's short name and version.
fn message_name(type_name: &str) -> String {
    let mut parts = type_name.split('.');
    let (_, name, version) = (parts.next(), parts.next(), parts.next());
    match (name, version) {
        (Some(n), Some(v)) => format!("{n} ({v})"),
        _ => type_name.to_owned(),
    }
}

fn subscriber(s: &Subscription) -> String {
    let mut notes = vec![s.buffer.to_string()];
    if s.wakes {
        notes.push("wakes".to_owned());
    }
    match s.flow {
        Flow::SameTick => {}
        Flow::Later => notes.push("later".to_owned()),
        Flow::OnDemand => notes.push("on demand".to_owned()),
    }
    if s.history > 0 {
        notes.push(format!("history {}", s.history));
    }
    format!("{} ({})", s.role.name(), notes.join("; "))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_service_is_a_row_with_its_subscribers() {
        let table = markdown_table();
        assert_eq!(table.lines().count(), 2 + ServiceId::ALL.len());
        let tick = table
            .lines()
            .find(|l| l.starts_with("| `teleop/tick` |"))
            .expect("the tick's row");
        assert!(tick.contains("| Tick (v1) | clock |"), "{tick}");
        assert!(tick.contains("driver (8; wakes)"), "{tick}");
        assert!(tick.contains("launcher (512; later)"), "{tick}");
    }
}
