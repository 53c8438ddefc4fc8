//! The console's login: a secret per run, exchanged for a session cookie,
//! and the slow-down of an address that keeps guessing. No transport here:
//! the server asks [`Login`] and answers what it says.

use std::collections::{HashMap, HashSet};
use std::io::Write;
use std::net::IpAddr;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Name of the session cookie.
pub const COOKIE: &str = "teleop-console-session";

/// The file in the run directory that holds the run's secret.
pub const SECRET_FILE: &str = "console-secret";

/// Shortest secret accepted from a file: guessing it must be hopeless.
pub const MIN_SECRET_LEN: usize = 16;

/// Wrong secrets from one address before it has to wait.
const FREE_FAILURES: u32 = 3;

/// The longest an address waits between two guesses.
const MAX_WAIT: Duration = Duration::from_secs(60);

/// The alphabet of generated secrets: no look-alike characters, so a person
/// can copy one from a terminal to a headset's keyboard.
const ALPHABET: &[u8] = b"abcdefghjkmnpqrstuvwxyz23456789";

/// Characters of a generated secret: 24 of 31 symbols, about 119 bits.
const GENERATED_LEN: usize = 24;

/// The secret could not be read, made or kept.
#[derive(Debug, thiserror::Error)]
pub enum SecretError {
    /// The secret file could not be read.
    #[error("reading the console's secret from {path}")]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// The file holds a secret too short to be one.
    #[error(
        "the console's secret in {path} has {len} characters; it needs at least {MIN_SECRET_LEN}"
    )]
    TooShort {
        /// The file.
        path: PathBuf,
        /// Its length (trimmed).
        len: usize,
    },
    /// The secret file could not be written.
    #[error("writing the console's secret to {path}")]
    Write {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
}

/// The run's secret: what a person types (or pastes) once per browser.
#[derive(Clone, PartialEq, Eq)]
pub struct Secret(String);

impl std::fmt::Debug for Secret {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Secret(..)")
    }
}

impl Secret {
    /// A fresh secret from the operating system's randomness (a login is
    /// the one random thing that must not be reproducible from a seed).
    pub fn generate() -> Self {
        let mut bytes = [0u8; GENERATED_LEN];
        rand::fill(&mut bytes[..]);
        Self(
            bytes
                .iter()
                .map(|b| ALPHABET[usize::from(*b) % ALPHABET.len()] as char)
                .collect(),
        )
    }

    /// The secret in `path` (surrounding white space trimmed).
    pub fn read(path: &Path) -> Result<Self, SecretError> {
        let text = std::fs::read_to_string(path).map_err(|source| SecretError::Read {
            path: path.to_owned(),
            source,
        })?;
        let secret = text.trim();
        if secret.chars().count() < MIN_SECRET_LEN {
            return Err(SecretError::TooShort {
                path: path.to_owned(),
                len: secret.chars().count(),
            });
        }
        Ok(Self(secret.to_owned()))
    }

    /// Writes the secret to a new file `path` only its owner may read.
    pub fn write_owner_only(&self, path: &Path) -> Result<(), SecretError> {
        use std::os::unix::fs::OpenOptionsExt;
        let write = || -> std::io::Result<()> {
            let mut file = std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .mode(0o600)
                .open(path)?;
            writeln!(file, "{}", self.0)
        };
        write().map_err(|source| SecretError::Write {
            path: path.to_owned(),
            source,
        })
    }

    /// The secret's text, to print once for the person.
    pub fn expose(&self) -> &str {
        &self.0
    }

    /// Whether `guess` is the secret, in time that does not depend on where
    /// the two first differ.
    pub fn matches(&self, guess: &str) -> bool {
        let (a, b) = (self.0.as_bytes(), guess.as_bytes());
        a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
    }
}

/// What a login attempt comes to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Attempt {
    /// The secret was right: the new session's token, for the cookie.
    Accepted(SessionToken),
    /// The secret was wrong (and counted).
    Refused,
    /// The address guessed wrong too often: not checked, try again after
    /// the wait.
    Wait(Duration),
}

/// A session's token: 128 random bits, hex in the cookie.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct SessionToken(u128);

impl SessionToken {
    fn generate() -> Self {
        Self(rand::random())
    }

    /// The cookie's value.
    pub fn to_cookie_value(self) -> String {
        format!("{:032x}", self.0)
    }

    /// The token a cookie's value names, if it is one.
    pub fn parse(value: &str) -> Option<Self> {
        (value.len() == 32)
            .then(|| u128::from_str_radix(value, 16).ok())
            .flatten()
            .map(Self)
    }
}

/// One address's wrong guesses.
#[derive(Debug, Clone, Copy)]
struct Failures {
    count: u32,
    last: Instant,
}

impl Failures {
    /// How long the address must wait after its last wrong guess: nothing
    /// for the first few, then doubling from a second up to a minute.
    fn wait(&self) -> Duration {
        match self.count.checked_sub(FREE_FAILURES + 1) {
            None => Duration::ZERO,
            Some(over) => Duration::from_secs(1u64 << over.min(6)).min(MAX_WAIT),
        }
    }
}

/// Counts of what the login refused.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Refusals {
    /// Wrong secrets.
    pub wrong_secret: u64,
    /// Attempts not checked because their address had to wait.
    pub slowed: u64,
    /// Requests (pages, sockets, socket messages) without a valid session.
    pub no_session: u64,
}

#[derive(Debug, Default)]
struct State {
    sessions: HashSet<SessionToken>,
    failures: HashMap<IpAddr, Failures>,
    refusals: Refusals,
}

/// The login of one console: its secret, the sessions it gave out and the
/// addresses that guessed wrong.
#[derive(Debug)]
pub struct Login {
    secret: Secret,
    state: Mutex<State>,
}

impl Login {
    /// A login for `secret`, with no session yet.
    pub fn new(secret: Secret) -> Self {
        Self {
            secret,
            state: Mutex::default(),
        }
    }

    fn state(&self) -> std::sync::MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// `from` offers `guess` at `now`.
    pub fn attempt(&self, from: IpAddr, guess: &str, now: Instant) -> Attempt {
        let mut state = self.state();
        if let Some(f) = state.failures.get(&from) {
            let left = f
                .wait()
                .saturating_sub(now.saturating_duration_since(f.last));
            if !left.is_zero() {
                state.refusals.slowed += 1;
                return Attempt::Wait(left);
            }
        }
        if self.secret.matches(guess) {
            state.failures.remove(&from);
            let token = SessionToken::generate();
            state.sessions.insert(token);
            Attempt::Accepted(token)
        } else {
            state.refusals.wrong_secret += 1;
            let f = state.failures.entry(from).or_insert(Failures {
                count: 0,
                last: now,
            });
            f.count += 1;
            f.last = now;
            Attempt::Refused
        }
    }

    /// Whether `token` is a session this console gave out and has not
    /// ended; a request without one is counted.
    pub fn admits(&self, token: Option<SessionToken>) -> bool {
        let mut state = self.state();
        let ok = token.is_some_and(|t| state.sessions.contains(&t));
        if !ok {
            state.refusals.no_session += 1;
        }
        ok
    }

    /// Ends session `token` (a logout).
    pub fn end(&self, token: SessionToken) {
        self.state().sessions.remove(&token);
    }

    /// What was refused so far.
    pub fn refusals(&self) -> Refusals {
        self.state().refusals
    }
}

/// The session token in a request's `Cookie` header values, if any.
pub fn token_in_cookies<'a>(headers: impl IntoIterator<Item = &'a str>) -> Option<SessionToken> {
    headers
        .into_iter()
        .flat_map(|h| h.split(';'))
        .filter_map(|pair| pair.trim().split_once('='))
        .find(|(name, _)| *name == COOKIE)
        .and_then(|(_, value)| SessionToken::parse(value.trim()))
}

/// The `Set-Cookie` value for session `token`: not readable by scripts,
/// never sent by another site's page, over TLS only when `secure`.
pub fn set_cookie(token: SessionToken, secure: bool) -> String {
    format!(
        "{COOKIE}={}; Path=/; HttpOnly; SameSite=Strict{}",
        token.to_cookie_value(),
        if secure { "; Secure" } else { "" }
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    const HERE: IpAddr = IpAddr::V4(std::net::Ipv4Addr::new(192, 168, 1, 7));
    const THERE: IpAddr = IpAddr::V4(std::net::Ipv4Addr::new(192, 168, 1, 8));

    fn login() -> Login {
        Login::new(Secret("correct-horse-battery".to_owned()))
    }

    #[test]
    fn the_right_secret_gives_a_session_and_a_wrong_one_is_counted() {
        let login = login();
        let now = Instant::now();
        assert_eq!(login.attempt(HERE, "guess", now), Attempt::Refused);
        let Attempt::Accepted(token) = login.attempt(HERE, "correct-horse-battery", now) else {
            panic!("the secret is accepted");
        };
        assert!(login.admits(Some(token)));
        assert!(!login.admits(None));
        assert!(!login.admits(Some(SessionToken(7))));
        login.end(token);
        assert!(!login.admits(Some(token)));
        assert_eq!(
            login.refusals(),
            Refusals {
                wrong_secret: 1,
                slowed: 0,
                no_session: 3
            }
        );
    }

    #[test]
    fn an_address_that_keeps_guessing_waits_longer_each_time_and_others_do_not() {
        let login = login();
        let t0 = Instant::now();
        for _ in 0..FREE_FAILURES {
            assert_eq!(login.attempt(HERE, "guess", t0), Attempt::Refused);
        }
        // The fourth wrong guess earns a wait of a second...
        assert_eq!(login.attempt(HERE, "guess", t0), Attempt::Refused);
        assert_eq!(
            login.attempt(HERE, "correct-horse-battery", t0),
            Attempt::Wait(Duration::from_secs(1)),
            "even the right secret waits: the wait is not a hint"
        );
        // ...another address is not held up...
        assert!(matches!(
            login.attempt(THERE, "correct-horse-battery", t0),
            Attempt::Accepted(_)
        ));
        // ...and the next wrong guess doubles it.
        let t1 = t0 + Duration::from_secs(1);
        assert_eq!(login.attempt(HERE, "guess", t1), Attempt::Refused);
        assert_eq!(
            login.attempt(HERE, "guess", t1 + Duration::from_millis(500)),
            Attempt::Wait(Duration::from_millis(1500))
        );
        let late = t1 + Duration::from_secs(2);
        assert!(matches!(
            login.attempt(HERE, "correct-horse-battery", late),
            Attempt::Accepted(_)
        ));
        assert_eq!(login.refusals().slowed, 2);
        // Success forgives the address.
        assert_eq!(login.attempt(HERE, "guess", late), Attempt::Refused);
    }

    #[test]
    fn the_wait_stops_growing_at_a_minute() {
        let f = Failures {
            count: 40,
            last: Instant::now(),
        };
        assert_eq!(f.wait(), MAX_WAIT);
    }

    #[test]
    fn generated_secrets_are_long_distinct_and_typeable() {
        let (a, b) = (Secret::generate(), Secret::generate());
        assert_ne!(a, b);
        assert_eq!(a.expose().len(), GENERATED_LEN);
        assert!(a.expose().bytes().all(|c| ALPHABET.contains(&c)));
        assert!(a.matches(a.expose()) && !a.matches(b.expose()) && !a.matches(""));
        assert_eq!(format!("{a:?}"), "Secret(..)", "a log never shows it");
    }

    #[test]
    fn a_secret_file_is_owner_only_and_a_short_one_is_refused() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().expect("dir");
        let path = dir.path().join(SECRET_FILE);
        let secret = Secret::generate();
        secret.write_owner_only(&path).expect("written");
        let mode = std::fs::metadata(&path).expect("meta").permissions().mode();
        assert_eq!(mode & 0o777, 0o600);
        assert_eq!(Secret::read(&path).expect("read"), secret);
        assert!(secret.write_owner_only(&path).is_err(), "never overwritten");
        let short = dir.path().join("short");
        std::fs::write(&short, "abc\n").expect("write");
        assert!(matches!(
            Secret::read(&short),
            Err(SecretError::TooShort { len: 3, .. })
        ));
    }

    #[test]
    fn the_cookie_round_trips_and_other_cookies_are_ignored() {
        let token = SessionToken(0xdead_beef);
        let set = set_cookie(token, true);
        assert!(
            set.contains("HttpOnly") && set.contains("SameSite=Strict") && set.ends_with("Secure")
        );
        let value = token.to_cookie_value();
        let header = format!("theme=dark; {COOKIE}={value}");
        assert_eq!(token_in_cookies([header.as_str()]), Some(token));
        assert_eq!(token_in_cookies(["theme=dark"]), None);
        assert_eq!(token_in_cookies([format!("{COOKIE}=zz").as_str()]), None);
        assert!(!set_cookie(token, false).contains("Secure"));
    }
}
