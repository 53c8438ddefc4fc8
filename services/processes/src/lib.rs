//! The group's processes: each stage's loop over iceoryx2 ([`loops`]) and
//! the thin mains in `src/bin/` that read the profile, set the stage up
//! from it and run its loop. The stage crates hold the stages and know no
//! transport; this crate is where iceoryx2 meets them.

#![warn(missing_docs)]

pub mod loops;
