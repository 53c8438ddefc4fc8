//! The link's authentication: a key both ends share and an HMAC-SHA256 tag
//! on every datagram, so a datagram forged or altered by anyone without the
//! key is dropped (and counted) before it is decoded.
//!
//! An authenticated datagram is the plain one ([`crate::wire`]) with bit 31
//! of the header's `flags` set ([`FLAG_AUTHENTICATED`]) and a 32-byte tag
//! appended: HMAC-SHA256 under the key over every byte before the tag
//! (header with that bit set, then the body). Replays of genuine datagrams
//! are refused by the receiver's sequence check (strictly increasing per
//! session) and, for a `RESET` of a session that was already replaced, by
//! the controller's memory of retired sessions.
//!
//! The key is 32 bytes, written as 64 hex digits in a file that only its
//! owner may read (mode `0600` or `0400`; a key readable by others is
//! refused, as ssh refuses such a private key). Without a key both ends
//! speak plain datagrams, on loopback only.

use std::fmt;
use std::path::{Path, PathBuf};

use hmac::{Hmac, Mac};
use sha2::Sha256;

use crate::validate::DropReason;
use crate::wire::{HEADER_SIZE, MAGIC, STATE_SIZE};

/// Header flag (both kinds): the datagram carries a tag.
pub const FLAG_AUTHENTICATED: u32 = 1 << 31;
/// Bytes of the tag.
pub const TAG_SIZE: usize = 32;
/// Bytes of the key.
pub const KEY_SIZE: usize = 32;
/// The largest datagram either end sends: a state with its tag.
pub const MAX_DATAGRAM: usize = STATE_SIZE + TAG_SIZE;

/// Offset of the header's `flags`.
const FLAGS_AT: usize = 12;

/// The key could not be used.
#[derive(Debug, thiserror::Error)]
pub enum KeyError {
    /// The file could not be read.
    #[error("cannot read the link key {path}: {source}")]
    Read {
        /// The key file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// Others than its owner may read or write the file.
    #[error(
        "the link key {path} has mode {mode:o}: others than its owner can access it (chmod 600 it)"
    )]
    Permissions {
        /// The key file.
        path: PathBuf,
        /// Its permission bits.
        mode: u32,
    },
    /// The file does not hold 64 hex digits.
    #[error("the link key {path} must hold 64 hex digits (32 bytes): {reason}")]
    Format {
        /// The key file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
}

/// The shared key, keyed into HMAC-SHA256 once (each datagram clones the
/// keyed state). Its `Debug` never shows the key.
#[derive(Clone)]
pub struct LinkKey {
    mac: Hmac<Sha256>,
}

impl fmt::Debug for LinkKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("LinkKey(..)")
    }
}

impl PartialEq for LinkKey {
    /// Keys compare by the tag they give a fixed message (no access to the
    /// key bytes, which the keyed state does not keep).
    fn eq(&self, other: &Self) -> bool {
        self.tag(b"teleop link key") == other.tag(b"teleop link key")
    }
}

impl LinkKey {
    /// The key of `bytes`.
    pub fn from_bytes(bytes: &[u8; KEY_SIZE]) -> Self {
        Self {
            mac: <Hmac<Sha256> as Mac>::new_from_slice(bytes)
                .expect("HMAC accepts keys of any length"),
        }
    }

    /// Reads the key file at `path`: owner-only permissions, 64 hex digits
    /// (surrounding whitespace ignored).
    pub fn load(path: &Path) -> Result<Self, KeyError> {
        use std::os::unix::fs::PermissionsExt;
        let read = |source| KeyError::Read {
            path: path.to_owned(),
            source,
        };
        let mode = std::fs::metadata(path).map_err(read)?.permissions().mode() & 0o777;
        if mode & 0o077 != 0 {
            return Err(KeyError::Permissions {
                path: path.to_owned(),
                mode,
            });
        }
        let text = std::fs::read_to_string(path).map_err(read)?;
        let format = |reason: String| KeyError::Format {
            path: path.to_owned(),
            reason,
        };
        let hex = text.trim();
        if hex.len() != 2 * KEY_SIZE {
            return Err(format(format!("{} characters", hex.len())));
        }
        let mut bytes = [0u8; KEY_SIZE];
        for (i, byte) in bytes.iter_mut().enumerate() {
            *byte = hex
                .get(2 * i..2 * i + 2)
                .and_then(|pair| u8::from_str_radix(pair, 16).ok())
                .ok_or_else(|| format(format!("not a hex digit pair at {}", 2 * i)))?;
        }
        Ok(Self::from_bytes(&bytes))
    }

    fn tag(&self, data: &[u8]) -> [u8; TAG_SIZE] {
        let mut mac = self.mac.clone();
        mac.update(data);
        mac.finalize().into_bytes().into()
    }

    fn verify(&self, data: &[u8], tag: &[u8]) -> bool {
        let mut mac = self.mac.clone();
        mac.update(data);
        // Constant time: the comparison tells an attacker nothing.
        mac.verify_slice(tag).is_ok()
    }
}

/// How one end frames its datagrams: plain (no key) or authenticated.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Framing {
    key: Option<LinkKey>,
}

impl Framing {
    /// Plain datagrams (loopback only).
    pub fn plain() -> Self {
        Self { key: None }
    }

    /// Authenticated datagrams under `key`.
    pub fn authenticated(key: LinkKey) -> Self {
        Self { key: Some(key) }
    }

    /// Framing with `key` if there is one.
    pub fn with_key(key: Option<LinkKey>) -> Self {
        Self { key }
    }

    /// Whether datagrams carry a tag.
    pub fn is_authenticated(&self) -> bool {
        self.key.is_some()
    }

    /// The datagram to send for the encoded `plain` datagram, built in
    /// `out`: `plain` itself, or `plain` with [`FLAG_AUTHENTICATED`] and
    /// its tag.
    pub fn seal<'a>(&self, plain: &[u8], out: &'a mut [u8; MAX_DATAGRAM]) -> &'a [u8] {
        let n = plain.len().min(MAX_DATAGRAM - TAG_SIZE);
        out[..n].copy_from_slice(&plain[..n]);
        let Some(key) = &self.key else {
            return &out[..n];
        };
        if n >= HEADER_SIZE {
            let flags = read_flags(&out[..n]) | FLAG_AUTHENTICATED;
            out[FLAGS_AT..FLAGS_AT + 4].copy_from_slice(&flags.to_le_bytes());
        }
        let tag = key.tag(&out[..n]);
        out[n..n + TAG_SIZE].copy_from_slice(&tag);
        &out[..n + TAG_SIZE]
    }

    /// The plain datagram inside received `bytes`, for [`crate::wire::decode`]:
    /// with a key, a datagram without a valid tag is refused
    /// ([`DropReason::Auth`]) and the flag is cleared from an accepted one;
    /// without a key, an authenticated datagram is refused (it cannot be
    /// checked). A datagram shorter than the header or without the magic
    /// goes on to the decoder, which refuses it for that.
    pub fn open<'a>(&self, bytes: &'a mut [u8]) -> Result<&'a [u8], DropReason> {
        if bytes.len() < HEADER_SIZE || bytes[..4] != MAGIC.to_le_bytes() {
            return Ok(bytes);
        }
        let flagged = read_flags(bytes) & FLAG_AUTHENTICATED != 0;
        let Some(key) = &self.key else {
            return if flagged {
                Err(DropReason::Auth)
            } else {
                Ok(bytes)
            };
        };
        if !flagged || bytes.len() < HEADER_SIZE + TAG_SIZE {
            return Err(DropReason::Auth);
        }
        let n = bytes.len() - TAG_SIZE;
        let (data, tag) = bytes.split_at_mut(n);
        if !key.verify(data, tag) {
            return Err(DropReason::Auth);
        }
        let flags = read_flags(data) & !FLAG_AUTHENTICATED;
        data[FLAGS_AT..FLAGS_AT + 4].copy_from_slice(&flags.to_le_bytes());
        Ok(data)
    }
}

fn read_flags(bytes: &[u8]) -> u32 {
    let mut b = [0u8; 4];
    b.copy_from_slice(&bytes[FLAGS_AT..FLAGS_AT + 4]);
    u32::from_le_bytes(b)
}

#[cfg(test)]
mod tests;
