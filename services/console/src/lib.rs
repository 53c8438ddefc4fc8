//! The console: a person at the controls, in a browser, with nothing to
//! install. It serves a page that draws the robot's scene in 3D (three.js,
//! vendored in `web/console/vendor`), shows the launcher's figures and the
//! agent's agreement with the operator, and takes the person's controls
//! (gamma) over a WebSocket.
//!
//! - [`view`]: the picture of the group, one entry point per message, and
//!   the page's frames as JSON.
//! - [`controls`]: what a page may send, checked (anything else is dropped
//!   and counted).
//! - [`server`]: the HTTP routes and the WebSocket sessions.
//! - [`auth`]: the run's secret, the sessions it opens, the slow-down of
//!   wrong guesses; [`tls`]: the certificate and the TLS listener.
//! - its process loop is `teleop_processes::loops::console`; optional and
//!   outside the loop, like the assist.
//!
//! Wire to the page (JSON text frames): `{"type":"shapes", ...}` when a
//! scene starts (see [`view::ShapesJson`]), `{"type":"frame", ...}` at the
//! frame rate ([`view::FrameJson`]); from the page:
//! `{"type":"set-gamma","gamma":0.5}`.

#![warn(missing_docs)]

pub mod auth;
pub mod controls;
pub mod server;
pub mod settings;
pub mod tls;
pub mod view;

pub use settings::ConsoleSettings;
