//! What the link refused, counted from zenoh's own events: a connection
//! whose TLS handshake failed (no certificate of the link's authority), and
//! a sample the access control dropped (a service the other host's roles
//! do not publish). Only those two kinds of event are listened to, so the
//! rest of zenoh's logging costs nothing.

use std::collections::HashSet;
use std::fmt::Write as _;
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};

use tracing::field::{Field, Visit};
use tracing::{Event, Metadata, Subscriber};
use tracing_subscriber::layer::{Context, Layer};

/// The refusals so far.
#[derive(Debug)]
pub struct Refusals {
    /// Connections refused in the TLS handshake.
    pub connections: AtomicU64,
    /// Samples the access control dropped.
    pub samples: AtomicU64,
    /// The key expressions a refusal was said for (each once).
    pub said: Mutex<Option<HashSet<String>>>,
}

/// Connection refusals said in full before only every hundredth is.
const SAID_IN_FULL: u64 = 5;

/// Where zenoh says each refusal.
const TLS_TARGET: &str = "zenoh_link_tls";
const ACL_TARGET: &str = "zenoh::net::routing::interceptor::access_control";

/// The layer that counts (and says) refusals.
pub struct Counting(pub &'static Refusals);

fn interesting(meta: &Metadata<'_>) -> bool {
    meta.target().starts_with(TLS_TARGET) || meta.target().starts_with(ACL_TARGET)
}

struct Message(String);

impl Visit for Message {
    fn record_debug(&mut self, field: &Field, value: &dyn std::fmt::Debug) {
        if field.name() == "message" {
            let _ = write!(self.0, "{value:?}");
        }
    }
}

impl<S: Subscriber> Layer<S> for Counting {
    fn enabled(&self, meta: &Metadata<'_>, _: Context<'_, S>) -> bool {
        interesting(meta)
    }

    fn on_event(&self, event: &Event<'_>, _: Context<'_, S>) {
        let meta = event.metadata();
        if !interesting(meta) {
            return;
        }
        let mut message = Message(String::new());
        event.record(&mut message);
        // zenoh says a failed handshake as an accept error (with a hint
        // about open files that does not apply to it).
        let counter = if meta.target().starts_with(TLS_TARGET)
            && (message.0.starts_with("Can not accept TLS connection")
                || message
                    .0
                    .contains("Hint: increase the system open file limit"))
        {
            (
                &self.0.connections,
                "a connection without the link's certificate",
            )
        } else if meta.target().starts_with(ACL_TARGET) && message.0.contains("is unauthorized") {
            (&self.0.samples, "a message outside the other host's roles")
        } else {
            return;
        };
        let n = counter.0.fetch_add(1, Ordering::Relaxed) + 1;
        // A sample refusal is said once per key expression (the service);
        // a connection refusal the first few times.
        let say = if std::ptr::eq(counter.0, &self.0.samples) {
            let key = message.0.rsplit(' ').next().unwrap_or("").to_owned();
            let mut said = self.0.said.lock().unwrap_or_else(|e| e.into_inner());
            said.get_or_insert_with(HashSet::new).insert(key)
        } else {
            n <= SAID_IN_FULL || n % 100 == 0
        };
        if say {
            eprintln!(
                "teleop-link: refused {} ({n} so far): {}",
                counter.1, message.0
            );
        }
    }
}
