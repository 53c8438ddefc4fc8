//! The web side: the page and its assets (from `web/console/` in the
//! repository, built into the binary, no CDN) and the WebSocket that
//! sends each page its frames and takes its controls; with a login, every
//! route but `/login` needs the session the run's secret was exchanged
//! for, and with TLS all of it is served over HTTPS.

use std::net::SocketAddr;
use std::sync::mpsc::Sender;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use axum::Router;
use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::extract::{ConnectInfo, Form, Query, Request, State};
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::middleware::{self, Next};
use axum::response::{Html, IntoResponse, Response};
use axum::routing::{get, post};
use axum::serve::ListenerExt;
use tokio::sync::watch;
use tokio_rustls::rustls::ServerConfig;

use crate::auth::{self, Attempt, Login, SessionToken};
use crate::controls::{self, Control, DropReason, MessageKind, RateLimit};
use crate::tls::TlsListener;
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

/// The login page; `<!-- message -->` is replaced by why it is shown again.
const LOGIN_PAGE: &str = include_str!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../web/console/login.html"
));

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
    /// The login, when a page needs the run's secret; none: open (loopback).
    pub login: Option<Login>,
    /// Whether the page is served over TLS (the cookie is then TLS-only).
    pub tls: bool,
}

impl Shared {
    fn view(&self) -> std::sync::MutexGuard<'_, ConsoleView> {
        self.view.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn dropped(&self, why: &DropReason) {
        self.view().control_dropped();
        tracing::warn!(reason = %why, "control from a page dropped");
    }

    /// Whether `token` may read and control (always, without a login); a
    /// refusal is counted.
    fn admits(&self, token: Option<SessionToken>) -> bool {
        let ok = self.login.as_ref().is_none_or(|l| l.admits(token));
        if !ok {
            self.view().request_refused();
        }
        ok
    }
}

/// The session token of a request's cookies.
fn session_of(headers: &HeaderMap) -> Option<SessionToken> {
    auth::token_in_cookies(
        headers
            .get_all(header::COOKIE)
            .iter()
            .filter_map(|v| v.to_str().ok()),
    )
}

/// The router: the assets and `/ws`, behind the login when there is one.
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
    app = app.route("/ws", get(socket));
    if shared.login.is_some() {
        // Routes added after the layer are outside it: the login itself.
        app = app
            .layer(middleware::from_fn_with_state(
                Arc::clone(&shared),
                require_session,
            ))
            .route("/login", get(login_link).post(login_form))
            .route("/logout", post(logout));
    }
    app.with_state(shared)
}

/// Lets a request with a session through; anything else is a 401 (the
/// login page, for the page itself).
async fn require_session(
    State(shared): State<Arc<Shared>>,
    request: Request,
    next: Next,
) -> Response {
    if shared.admits(session_of(request.headers())) {
        return next.run(request).await;
    }
    if request.uri().path() == "/" {
        login_page(StatusCode::UNAUTHORIZED, "")
    } else {
        (StatusCode::UNAUTHORIZED, "log in first: /login\n").into_response()
    }
}

/// The login page with `message`, as `status`.
fn login_page(status: StatusCode, message: &str) -> Response {
    let body = LOGIN_PAGE.replace("<!-- message -->", message);
    (
        status,
        [(header::CACHE_CONTROL, HeaderValue::from_static("no-store"))],
        Html(body),
    )
        .into_response()
}

/// The secret a person offers.
#[derive(Debug, serde::Deserialize)]
struct Offered {
    secret: Option<String>,
}

/// `GET /login`: the form, or (with `?secret=`, a link a person can open
/// on a headset) the attempt itself.
async fn login_link(
    State(shared): State<Arc<Shared>>,
    ConnectInfo(peer): ConnectInfo<SocketAddr>,
    Query(offered): Query<Offered>,
) -> Response {
    match offered.secret {
        Some(secret) => attempt(&shared, peer, &secret),
        None => login_page(StatusCode::OK, ""),
    }
}

/// `POST /login`: the form's attempt.
async fn login_form(
    State(shared): State<Arc<Shared>>,
    ConnectInfo(peer): ConnectInfo<SocketAddr>,
    Form(offered): Form<Offered>,
) -> Response {
    attempt(&shared, peer, offered.secret.as_deref().unwrap_or(""))
}

fn attempt(shared: &Shared, peer: SocketAddr, secret: &str) -> Response {
    let Some(login) = &shared.login else {
        return StatusCode::NOT_FOUND.into_response();
    };
    match login.attempt(peer.ip(), secret, Instant::now()) {
        Attempt::Accepted(token) => {
            tracing::info!(%peer, "a page logged in to the console");
            let cookie = auth::set_cookie(token, shared.tls);
            match HeaderValue::from_str(&cookie) {
                Ok(cookie) => (
                    StatusCode::SEE_OTHER,
                    [
                        (header::SET_COOKIE, cookie),
                        (header::LOCATION, HeaderValue::from_static("/")),
                    ],
                )
                    .into_response(),
                Err(_) => StatusCode::INTERNAL_SERVER_ERROR.into_response(),
            }
        }
        Attempt::Refused => {
            shared.view().request_refused();
            tracing::warn!(%peer, "wrong console secret");
            login_page(
                StatusCode::UNAUTHORIZED,
                "<p class=\"why\">That is not this run's secret.</p>",
            )
        }
        Attempt::Wait(wait) => {
            shared.view().request_refused();
            let seconds = wait.as_secs_f64().ceil().max(1.0) as u64;
            tracing::warn!(%peer, seconds, "console login slowed down after wrong secrets");
            let mut page = login_page(
                StatusCode::TOO_MANY_REQUESTS,
                &format!(
                    "<p class=\"why\">Too many wrong secrets from your address: try again in {seconds} s.</p>"
                ),
            );
            page.headers_mut()
                .insert(header::RETRY_AFTER, HeaderValue::from(seconds));
            page
        }
    }
}

/// `POST /logout`: ends the session.
async fn logout(State(shared): State<Arc<Shared>>, headers: HeaderMap) -> Response {
    if let (Some(login), Some(token)) = (&shared.login, session_of(&headers)) {
        login.end(token);
    }
    (
        StatusCode::SEE_OTHER,
        [(header::LOCATION, HeaderValue::from_static("/"))],
    )
        .into_response()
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
    let token = session_of(&headers);
    if !same_origin(&headers) {
        shared.dropped(&DropReason::Malformed(
            "a WebSocket from another origin".to_owned(),
        ));
        return (StatusCode::FORBIDDEN, "another origin's page").into_response();
    }
    let stop = shared.stop.clone();
    ws.max_message_size(MAX_SOCKET_MESSAGE)
        .on_upgrade(move |socket| session(socket, shared, stop, token))
}

/// Device ids of the pages' devices: one per session.
static NEXT_DEVICE: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(1);

/// One page: frames out at the frame rate, controls and device reports in,
/// each while its session (`token`, with a login) lasts.
async fn session(
    mut socket: WebSocket,
    shared: Arc<Shared>,
    mut stop: watch::Receiver<bool>,
    token: Option<SessionToken>,
) {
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
                if !shared.admits(token) {
                    return;
                }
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
                    if !shared.admits(token) {
                        return;
                    }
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

/// Serves `listener` on this thread until [`Shared::stop`] turns true,
/// over TLS with `tls`.
pub fn serve(
    listener: std::net::TcpListener,
    shared: Arc<Shared>,
    tls: Option<Arc<ServerConfig>>,
) -> std::io::Result<()> {
    listener.set_nonblocking(true)?;
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    runtime.block_on(async move {
        let listener = tokio::net::TcpListener::from_std(listener)?;
        let mut wait = shared.stop.clone();
        let stopped = async move {
            let _ = wait.wait_for(|s| *s).await;
        };
        let app = router(shared).into_make_service_with_connect_info::<SocketAddr>();
        match tls {
            None => {
                axum::serve(listener, app)
                    .with_graceful_shutdown(stopped)
                    .await
            }
            Some(config) => {
                let listener = TlsListener::new(listener, config)?.tap_io(|_| {});
                axum::serve(listener, app)
                    .with_graceful_shutdown(stopped)
                    .await
            }
        }
    })
}
