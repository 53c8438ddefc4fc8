//! The console's login and TLS through its real server on a loopback
//! socket: without the run's secret nothing is served but the login, a
//! wrong secret is a 401 and counted, an address that keeps guessing is
//! slowed down, and over TLS the same holds behind a certificate that
//! `curl` checks.

use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::process::Command;
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use teleop_console::auth::{Login, Secret};
use teleop_console::server::{Shared, serve};
use teleop_console::tls::{CertificateSource, server_config};
use teleop_console::view::ConsoleView;

const SECRET: &str = "a-test-secret-of-some-length";

/// A console serving on a free loopback port; stops when dropped.
struct Console {
    port: u16,
    shared: Arc<Shared>,
    stop: tokio::sync::watch::Sender<bool>,
    web: Option<std::thread::JoinHandle<std::io::Result<()>>>,
    _controls: mpsc::Receiver<teleop_console::controls::Control>,
}

impl Console {
    fn start(tls: Option<Arc<tokio_rustls::rustls::ServerConfig>>) -> Self {
        let dir = tempfile::tempdir().expect("dir");
        let path = dir.path().join("secret");
        std::fs::write(&path, SECRET).expect("secret");
        let listener = TcpListener::bind("127.0.0.1:0").expect("bind");
        let port = listener.local_addr().expect("addr").port();
        let (tx, rx) = mpsc::channel();
        let (stop, stop_rx) = tokio::sync::watch::channel(false);
        let shared = Arc::new(Shared {
            view: Mutex::new(ConsoleView::new()),
            controls: Mutex::new(tx),
            frame_period: Duration::from_millis(50),
            stop: stop_rx,
            login: Some(Login::new(Secret::read(&path).expect("read"))),
            tls: tls.is_some(),
        });
        let web = {
            let shared = Arc::clone(&shared);
            std::thread::spawn(move || serve(listener, shared, tls))
        };
        Self {
            port,
            shared,
            stop,
            web: Some(web),
            _controls: rx,
        }
    }

    /// One request's whole answer (status line, headers, body).
    fn request(&self, request: &str) -> String {
        let mut s = TcpStream::connect(("127.0.0.1", self.port)).expect("connect");
        s.set_read_timeout(Some(Duration::from_secs(5)))
            .expect("timeout");
        s.write_all(request.as_bytes()).expect("write");
        let mut answer = Vec::new();
        let mut buf = [0u8; 4096];
        // Kept-alive and upgraded sockets stay open: read one answer.
        while let Ok(n) = s.read(&mut buf) {
            if n == 0 {
                break;
            }
            answer.extend_from_slice(&buf[..n]);
            if answer_complete(&answer) {
                break;
            }
        }
        String::from_utf8_lossy(&answer).into_owned()
    }

    fn get(&self, path: &str, cookie: Option<&str>) -> String {
        let cookie = cookie
            .map(|c| format!("Cookie: {c}\r\n"))
            .unwrap_or_default();
        self.request(&format!(
            "GET {path} HTTP/1.1\r\nHost: 127.0.0.1:{}\r\n{cookie}Connection: close\r\n\r\n",
            self.port
        ))
    }

    fn upgrade(&self, cookie: Option<&str>) -> String {
        let cookie = cookie
            .map(|c| format!("Cookie: {c}\r\n"))
            .unwrap_or_default();
        self.request(&format!(
            "GET /ws HTTP/1.1\r\nHost: 127.0.0.1:{0}\r\nOrigin: http://127.0.0.1:{0}\r\n{cookie}Connection: Upgrade\r\n\
             Upgrade: websocket\r\nSec-WebSocket-Version: 13\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n\r\n",
            self.port
        ))
    }

    fn log_in(&self, secret: &str) -> String {
        let body = format!("secret={secret}");
        self.request(&format!(
            "POST /login HTTP/1.1\r\nHost: 127.0.0.1:{}\r\nContent-Type: application/x-www-form-urlencoded\r\n\
             Content-Length: {}\r\nConnection: close\r\n\r\n{body}",
            self.port,
            body.len()
        ))
    }

    fn refused(&self) -> u64 {
        self.shared.view.lock().expect("view").controls().refused
    }
}

impl Drop for Console {
    fn drop(&mut self) {
        let _ = self.stop.send(true);
        if let Some(web) = self.web.take() {
            let _ = web.join();
        }
    }
}

/// Whether `answer` holds its headers and as much body as they announce.
fn answer_complete(answer: &[u8]) -> bool {
    let text = String::from_utf8_lossy(answer);
    let Some(end) = text.find("\r\n\r\n") else {
        return false;
    };
    let length = text[..end]
        .lines()
        .find_map(|l| {
            l.to_ascii_lowercase()
                .strip_prefix("content-length: ")
                .map(str::to_owned)
        })
        .and_then(|v| v.trim().parse::<usize>().ok())
        .unwrap_or(0);
    answer.len() >= end + 4 + length
}

fn status(answer: &str) -> &str {
    answer.lines().next().unwrap_or("")
}

/// The `name=value` of the session cookie an answer sets.
fn session_cookie(answer: &str) -> String {
    answer
        .lines()
        .find_map(|l| l.strip_prefix("set-cookie: "))
        .and_then(|c| c.split(';').next())
        .expect("a session cookie")
        .to_owned()
}

#[test]
fn without_the_secret_a_page_reads_and_moves_nothing_and_guessing_is_slowed() {
    let console = Console::start(None);

    // Nothing but the login without a session.
    let page = console.get("/", None);
    assert!(status(&page).contains(" 401 "), "{page}");
    assert!(page.contains("name=\"secret\""), "the login form: {page}");
    assert!(status(&console.get("/console.js", None)).contains(" 401 "));
    assert!(
        status(&console.upgrade(None)).contains(" 401 "),
        "no socket"
    );
    let forged = "teleop-console-session=0123456789abcdef0123456789abcdef";
    assert!(
        status(&console.upgrade(Some(forged))).contains(" 401 "),
        "a made-up session"
    );
    assert_eq!(console.refused(), 4);

    // The run's secret opens a session, and the session the page and socket.
    let answer = console.log_in(SECRET);
    assert!(status(&answer).contains(" 303 "), "{answer}");
    assert!(
        answer.contains("HttpOnly") && answer.contains("SameSite=Strict"),
        "{answer}"
    );
    let cookie = session_cookie(&answer);
    let page = console.get("/", Some(&cookie));
    assert!(
        status(&page).contains(" 200 ") && page.contains("console.js"),
        "{page}"
    );
    assert!(status(&console.upgrade(Some(&cookie))).contains(" 101 "));

    // Wrong secrets: 401 and counted, then the address waits (429).
    for _ in 0..4 {
        let answer = console.log_in("not-the-secret");
        assert!(status(&answer).contains(" 401 "), "{answer}");
        assert!(answer.contains("not this run's secret"), "{answer}");
    }
    let slowed = console.log_in(SECRET);
    assert!(status(&slowed).contains(" 429 "), "{slowed}");
    assert!(
        slowed.to_ascii_lowercase().contains("retry-after: 1"),
        "{slowed}"
    );
    let r = console.shared.login.as_ref().expect("login").refusals();
    assert_eq!((r.wrong_secret, r.slowed, r.no_session), (4, 1, 4));
    assert_eq!(console.refused(), 9);
    // The session given before still works.
    assert!(status(&console.get("/console.js", Some(&cookie))).contains(" 200 "));

    // A logout ends it.
    console.request(&format!(
        "POST /logout HTTP/1.1\r\nHost: 127.0.0.1:{}\r\nCookie: {cookie}\r\nContent-Length: 0\r\nConnection: close\r\n\r\n",
        console.port
    ));
    assert!(status(&console.get("/console.js", Some(&cookie))).contains(" 401 "));
}

#[test]
fn over_tls_the_login_is_behind_a_certificate_for_this_host() {
    let dir = tempfile::tempdir().expect("dir");
    let source = CertificateSource::SelfSigned(dir.path().join("console-tls"));
    let bind = "127.0.0.1:8640".parse().expect("addr");
    let config = server_config(&source, bind).expect("a certificate");
    let console = Console::start(Some(config));
    let (cert, _) = source.pem_files(bind).expect("files");
    let curl = |args: &[&str]| {
        let out = Command::new("curl")
            .args(["-sS", "--max-time", "10", "--cacert"])
            .arg(&cert)
            .args(args)
            .output()
            .expect("curl (Debian's curl package)");
        (
            out.status.success(),
            String::from_utf8_lossy(&out.stdout).into_owned(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let url = format!("https://127.0.0.1:{}", console.port);
    // The certificate names 127.0.0.1: curl checks it against its own copy.
    let (ok, body, err) = curl(&["-o", "/dev/null", "-w", "%{http_code}", &format!("{url}/")]);
    assert!(ok, "{err}");
    assert_eq!(body, "401");
    let (ok, headers, err) = curl(&[
        "-D",
        "-",
        "-o",
        "/dev/null",
        "-d",
        &format!("secret={SECRET}"),
        &format!("{url}/login"),
    ]);
    assert!(ok, "{err}");
    assert!(headers.contains(" 303"), "{headers}");
    assert!(
        headers.contains("; Secure"),
        "the cookie is TLS-only: {headers}"
    );
    let cookie = session_cookie(&headers);
    let (ok, code, err) = curl(&[
        "-o",
        "/dev/null",
        "-w",
        "%{http_code}",
        "-H",
        &format!("Cookie: {cookie}"),
        &format!("{url}/console.js"),
    ]);
    assert!(ok, "{err}");
    assert_eq!(code, "200");
    // Plain HTTP on the TLS port gets no page.
    let plain = console.get("/", None);
    assert!(!plain.contains("<html"), "{plain}");
}
