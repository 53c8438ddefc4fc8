//! What both ends do with a datagram before trusting it: the drop reasons,
//! their counters and the sequence check. The driver and the emulator use
//! the same code, so their counters mean the same thing.

use std::fmt;

use crate::wire::WireError;

/// Why a received datagram was dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DropReason {
    /// Shorter than the header or not the size of its kind.
    Size,
    /// Bad magic.
    Magic,
    /// Unknown version.
    Version,
    /// Unknown kind, or a kind that does not travel in this direction.
    Kind,
    /// Old, duplicate or replayed sequence number, or a foreign session.
    Sequence,
    /// A NaN or infinite value.
    NonFinite,
    /// A value outside its plausible range.
    OutOfRange,
    /// From an address other than the peer's.
    Source,
    /// Without a valid tag under the link's key (forged or altered), or
    /// tagged when the link has no key.
    Auth,
}

impl From<&WireError> for DropReason {
    fn from(e: &WireError) -> Self {
        match e {
            WireError::Size { .. } => DropReason::Size,
            WireError::Magic(_) => DropReason::Magic,
            WireError::Version(_) => DropReason::Version,
            WireError::Kind(_) => DropReason::Kind,
            WireError::NonFinite(_) => DropReason::NonFinite,
            WireError::OutOfRange { .. } => DropReason::OutOfRange,
        }
    }
}

/// Dropped datagrams by reason.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counters {
    /// [`DropReason::Size`].
    pub size: u64,
    /// [`DropReason::Magic`].
    pub magic: u64,
    /// [`DropReason::Version`].
    pub version: u64,
    /// [`DropReason::Kind`].
    pub kind: u64,
    /// [`DropReason::Sequence`].
    pub sequence: u64,
    /// [`DropReason::NonFinite`].
    pub non_finite: u64,
    /// [`DropReason::OutOfRange`].
    pub out_of_range: u64,
    /// [`DropReason::Source`].
    pub source: u64,
    /// [`DropReason::Auth`].
    pub auth: u64,
}

impl Counters {
    /// Counts one drop.
    pub fn record(&mut self, reason: DropReason) {
        let c = match reason {
            DropReason::Size => &mut self.size,
            DropReason::Magic => &mut self.magic,
            DropReason::Version => &mut self.version,
            DropReason::Kind => &mut self.kind,
            DropReason::Sequence => &mut self.sequence,
            DropReason::NonFinite => &mut self.non_finite,
            DropReason::OutOfRange => &mut self.out_of_range,
            DropReason::Source => &mut self.source,
            DropReason::Auth => &mut self.auth,
        };
        *c += 1;
    }

    /// Every drop.
    pub fn total(&self) -> u64 {
        self.size
            + self.magic
            + self.version
            + self.kind
            + self.sequence
            + self.non_finite
            + self.out_of_range
            + self.source
            + self.auth
    }
}

impl fmt::Display for Counters {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "dropped {}: size {} magic {} version {} kind {} sequence {} non-finite {} out-of-range {} source {} auth {}",
            self.total(),
            self.size,
            self.magic,
            self.version,
            self.kind,
            self.sequence,
            self.non_finite,
            self.out_of_range,
            self.source,
            self.auth
        )
    }
}

/// Accepts strictly increasing sequence numbers of one session (from 1).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SequenceGuard {
    last: u64,
}

impl SequenceGuard {
    /// Whether `seq` is newer than every accepted one; remembers it if so.
    pub fn accept(&mut self, seq: u64) -> bool {
        if seq > self.last {
            self.last = seq;
            true
        } else {
            false
        }
    }

    /// The newest accepted sequence number (0: none yet).
    pub fn last(&self) -> u64 {
        self.last
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn old_duplicate_and_zero_sequence_numbers_are_refused() {
        let mut g = SequenceGuard::default();
        assert!(!g.accept(0));
        assert!(g.accept(1));
        assert!(!g.accept(1));
        assert!(g.accept(5));
        assert!(!g.accept(3));
        assert_eq!(g.last(), 5);
    }

    #[test]
    fn counters_count_by_reason() {
        let mut c = Counters::default();
        for r in [
            DropReason::Size,
            DropReason::Magic,
            DropReason::Version,
            DropReason::Kind,
            DropReason::Sequence,
            DropReason::NonFinite,
            DropReason::OutOfRange,
            DropReason::Source,
            DropReason::Source,
            DropReason::Auth,
        ] {
            c.record(r);
        }
        assert_eq!(c.total(), 10);
        assert_eq!(c.auth, 1);
        assert_eq!(c.source, 2);
        assert!(c.to_string().starts_with("dropped 10:"), "{c}");
    }
}
