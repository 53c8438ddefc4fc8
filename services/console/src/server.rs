//! The web side: the page and its assets (from `web/console/` in the
//! repository, built into the binary, no CDN) and the WebSocket that
//! sends each page its frames and takes its controls.

use std::sync::mpsc::Sender;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use axum::Router;
use axum::extract::State;
use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use tokio::sync::watch;

use crate::controls::{self, Control, DropReason, MessageKind, RateLimit};
use crate::view::ConsoleView;

/// One asset: its path, its content type and its bytes.
struct Asset {
    path: &'static str,
    content_type: &'static str,
    bytes: &'static [u8],
}

macro_rules! asset {
    ($path:literal, $file:literal, $type:literal) => {
        Asset {
            path: $path,
            content_type: $type,
            bytes: include_bytes!(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../../web/console/",
                $file
            )),
        }
    };
}

/// The page and everything it loads.
const ASSETS: [Asset; 5] = [
    asset!("/", "index.html", "text/html; charset=utf-8"),
    asset!(
        "/console.js",
        "console.js",
        "text/javascript; charset=utf-8"
    ),
    asset!(
        "/vendor/three.module.min.js",
        "vendor/three.module.min.js",
        "text/javascript; charset=utf-8"
    ),
    asset!(
        "/vendor/OrbitControls.js",
        "vendor/OrbitControls.js",
        "text/javascript; charset=utf-8"
    ),
    asset!(
        "/vendor/LICENSE-three.txt",
        "vendor/LICENSE-three.txt",
        "text/plain; charset=utf-8"
    ),
];

/// Longest WebSocket message read at all; longer ones close the socket.
const MAX_SOCKET_MESSAGE: usize = 64 * 1024;

/// What the web side shares with the group side.
#[derive(Debug)]
pub struct Shared {
    /// The picture of the group.
    pub view: Mutex<ConsoleView>,
    /// Controls for the group side to apply.
    pub controls: Mutex<Sender<Control>>,
    /// Time between two frames to a page.
    pub frame_period: Duration,
    /// Turns true when the console stops: every page's session ends.
    pub stop: watch::Receiver<bool>,
}

impl Shared {
    fn view(&self) -> std::sync::MutexGuard<'_, ConsoleView> {
        self.view.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn dropped(&self, why: &DropReason) {
        self.view().control_dropped();
        tracing::warn!(reason = %why, "control from a page dropped");
    }
}

/// The router: the assets and `/ws`.
pub fn router(shared: Arc<Shared>) -> Router {
    let mut app = Router::new();
    for asset in &ASSETS {
        let (content_type, bytes) = (asset.content_type, asset.bytes);
        app = app.route(
            asset.path,
            get(move || async move {
                (
                    [
                        (header::CONTENT_TYPE, HeaderValue::from_static(content_type)),
                        (header::CACHE_CONTROL, HeaderValue::from_static("no-cache")),
                    ],
                    bytes,
                )
            }),
        );
    }
    app.route("/ws", get(socket)).with_state(shared)
}

/// Whether a WebSocket's `Origin` is this server's own page: a page of
/// another site in the operator's browser must not drive the robot.
fn same_origin(headers: &HeaderMap) -> bool {
    let Some(host) = headers.get(header::HOST).and_then(|h| h.to_str().ok()) else {
        return false;
    };
    match headers.get(header::ORIGIN).and_then(|o| o.to_str().ok()) {
        Some(origin) => origin == format!("http://{host}") || origin == format!("https://{host}"),
        // Not a browser (a test client, a tool): no page to protect from.
        None => true,
    }
}

async fn socket(
    ws: WebSocketUpgrade,
    headers: HeaderMap,
    State(shared): State<Arc<Shared>>,
) -> Response {
    if !same_origin(&headers) {
        shared.dropped(&DropReason::Malformed(
            "a WebSocket from another origin".to_owned(),
        ));
        return (StatusCode::FORBIDDEN, "another origin's page").into_response();
    }
    let stop = shared.stop.clone();
    ws.max_message_size(MAX_SOCKET_MESSAGE)
        .on_upgrade(move |socket| session(socket, shared, stop))
}

/// Device ids of the pages' devices: one per session.
static NEXT_DEVICE: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(1);

/// One page: frames out at the frame rate, controls and device reports in.
async fn session(mut socket: WebSocket, shared: Arc<Shared>, mut stop: watch::Receiver<bool>) {
    let mut frames = tokio::time::interval(shared.frame_period);
    frames.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut sent_version = 0;
    let mut limit = RateLimit::default();
    let mut device_limit = RateLimit::per_second(controls::MAX_DEVICE_MESSAGES_PER_SECOND);
    let device = NEXT_DEVICE.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let mut device_sequence = 0u64;
    loop {
        tokio::select! {
            _ = frames.tick() => {
                let (shapes, frame) = {
                    let view = shared.view();
                    let shapes = (view.version() != sent_version).then(|| view.shapes_message()).flatten();
                    if shapes.is_some() {
                        sent_version = view.version();
                    }
                    (shapes, view.frame_message())
                };
                for text in shapes.into_iter().chain(frame) {
                    if socket.send(Message::Text(text.into())).await.is_err() {
                        return;
                    }
                }
            }
            message = socket.recv() => match message {
                None | Some(Err(_)) | Some(Ok(Message::Close(_))) => return,
                Some(Ok(Message::Text(text))) => {
                    let now = shared_types::monotonic_ns();
                    let checked = match controls::kind(text.as_str()) {
                        MessageKind::Device => {
                            device_sequence += 1;
                            controls::parse_device(text.as_str(), device, device_sequence, now)
                                .and_then(|c| if device_limit.allow(now) { Ok(c) } else { Err(DropReason::RateLimited) })
                        }
                        MessageKind::Control => controls::parse(text.as_str())
                            .and_then(|c| if limit.allow(now) { Ok(c) } else { Err(DropReason::RateLimited) }),
                    };
                    match checked {
                        Ok(control) => {
                            let sent = shared
                                .controls
                                .lock()
                                .map(|tx| tx.send(control).is_ok())
                                .unwrap_or(false);
                            if !sent {
                                return;
                            }
                        }
                        Err(why) => shared.dropped(&why),
                    }
                }
                Some(Ok(Message::Binary(_))) => shared.dropped(&DropReason::Binary),
                Some(Ok(_)) => {}
            },
            _ = stop.changed() => return,
        }
    }
}

/// Serves `listener` on this thread until [`Shared::stop`] turns true.
pub fn serve(listener: std::net::TcpListener, shared: Arc<Shared>) -> std::io::Result<()> {
    listener.set_nonblocking(true)?;
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    runtime.block_on(async move {
        let listener = tokio::net::TcpListener::from_std(listener)?;
        let mut wait = shared.stop.clone();
        let app = router(shared);
        axum::serve(listener, app)
            .with_graceful_shutdown(async move {
                let _ = wait.wait_for(|s| *s).await;
            })
            .await
    })
}
