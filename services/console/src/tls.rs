//! TLS for the console (rustls): the person's own certificate and key, or
//! a self-signed certificate made on first use and kept for this host, so
//! a headset's browser that accepted it once keeps accepting it. A
//! listener that does each handshake on its own task, so a client that
//! connects and says nothing holds up no one.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

use tokio::net::{TcpListener, TcpStream};
use tokio::sync::mpsc;
use tokio_rustls::TlsAcceptor;
use tokio_rustls::rustls::ServerConfig;
use tokio_rustls::rustls::pki_types::pem::PemObject;
use tokio_rustls::rustls::pki_types::{CertificateDer, PrivateKeyDer};
use tokio_rustls::server::TlsStream;

/// Longest a client may take over its handshake.
const HANDSHAKE_TIMEOUT: Duration = Duration::from_secs(10);

/// Handshakes done and not yet taken by the server.
const READY_BACKLOG: usize = 32;

/// The certificate could not be read, made or used.
#[derive(Debug, thiserror::Error)]
pub enum TlsSetupError {
    /// A PEM file could not be read or holds no certificate or key.
    #[error("reading {what} from {path}")]
    Pem {
        /// The certificate or the key.
        what: &'static str,
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: tokio_rustls::rustls::pki_types::pem::Error,
    },
    /// The self-signed certificate could not be made.
    #[error("making the console's self-signed certificate")]
    Generate(#[source] rcgen::Error),
    /// The kept certificate could not be written.
    #[error("keeping the console's certificate in {path}")]
    Keep {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// rustls refused the certificate and key.
    #[error("the certificate and key do not make a TLS configuration")]
    Config(#[source] tokio_rustls::rustls::Error),
    /// No place to keep a generated certificate.
    #[error(
        "no directory to keep the console's certificate in: set HOME or XDG_DATA_HOME, or give console.tls-cert and console.tls-key"
    )]
    NoHome,
}

/// Where the certificate comes from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum CertificateSource {
    /// The person's own PEM files.
    Files {
        /// The certificate (chain).
        cert: PathBuf,
        /// Its private key.
        key: PathBuf,
    },
    /// Made on first use and kept in this directory.
    SelfSigned(PathBuf),
}

impl CertificateSource {
    /// The directory this host keeps its self-signed console certificate
    /// in: `$XDG_DATA_HOME/teleop/console-tls`, else
    /// `~/.local/share/teleop/console-tls`.
    pub fn kept_for_this_host() -> Result<Self, TlsSetupError> {
        let data = std::env::var_os("XDG_DATA_HOME")
            .filter(|d| !d.is_empty())
            .map(PathBuf::from)
            .or_else(|| {
                std::env::var_os("HOME")
                    .filter(|h| !h.is_empty())
                    .map(|h| PathBuf::from(h).join(".local/share"))
            })
            .ok_or(TlsSetupError::NoHome)?;
        Ok(Self::SelfSigned(data.join("teleop/console-tls")))
    }

    /// The PEM files to read, making the self-signed pair first where
    /// there is none yet (for `bind`'s address and this host's names).
    pub fn pem_files(&self, bind: SocketAddr) -> Result<(PathBuf, PathBuf), TlsSetupError> {
        match self {
            Self::Files { cert, key } => Ok((cert.clone(), key.clone())),
            Self::SelfSigned(dir) => {
                let (cert, key) = (dir.join("cert.pem"), dir.join("key.pem"));
                if !(cert.exists() && key.exists()) {
                    make_self_signed(dir, &cert, &key, bind)?;
                }
                Ok((cert, key))
            }
        }
    }
}

/// The names a person's browser may use for this host.
fn host_names(bind: SocketAddr) -> Vec<String> {
    let mut names = vec![
        "localhost".to_owned(),
        "127.0.0.1".to_owned(),
        "::1".to_owned(),
    ];
    if let Ok(host) = std::fs::read_to_string("/etc/hostname") {
        let host = host.trim();
        if !host.is_empty() {
            names.push(host.to_owned());
            names.push(format!("{host}.local"));
        }
    }
    if !bind.ip().is_unspecified() {
        names.push(bind.ip().to_string());
    }
    // The address this host reaches the network by (a UDP socket's local
    // address after connect; nothing is sent).
    let outward = std::net::UdpSocket::bind("0.0.0.0:0")
        .and_then(|s| s.connect("192.0.2.1:9").map(|()| s))
        .and_then(|s| s.local_addr());
    if let Ok(a) = outward
        && !a.ip().is_loopback()
        && !a.ip().is_unspecified()
    {
        names.push(a.ip().to_string());
    }
    names.sort();
    names.dedup();
    names
}

fn make_self_signed(
    dir: &Path,
    cert: &Path,
    key: &Path,
    bind: SocketAddr,
) -> Result<(), TlsSetupError> {
    use std::io::Write;
    use std::os::unix::fs::OpenOptionsExt;
    let names = host_names(bind);
    let mut params =
        rcgen::CertificateParams::new(names.clone()).map_err(TlsSetupError::Generate)?;
    params
        .distinguished_name
        .push(rcgen::DnType::CommonName, "teleop console");
    let signing_key = rcgen::KeyPair::generate().map_err(TlsSetupError::Generate)?;
    let made = params
        .self_signed(&signing_key)
        .map_err(TlsSetupError::Generate)?;
    let keep = |path: &Path, text: &str, mode: u32| {
        std::fs::create_dir_all(dir)
            .and_then(|()| {
                std::fs::OpenOptions::new()
                    .write(true)
                    .create(true)
                    .truncate(true)
                    .mode(mode)
                    .open(path)
            })
            .and_then(|mut f| f.write_all(text.as_bytes()))
            .map_err(|source| TlsSetupError::Keep {
                path: path.to_owned(),
                source,
            })
    };
    keep(key, &signing_key.serialize_pem(), 0o600)?;
    keep(cert, &made.pem(), 0o644)?;
    tracing::info!(
        cert = %cert.display(),
        names = ?names,
        "made the console's self-signed certificate (a browser asks to accept it once)"
    );
    Ok(())
}

/// The rustls configuration of `source` for a console bound at `bind`.
pub fn server_config(
    source: &CertificateSource,
    bind: SocketAddr,
) -> Result<Arc<ServerConfig>, TlsSetupError> {
    let (cert, key) = source.pem_files(bind)?;
    let pem = |what, path: &Path, e| TlsSetupError::Pem {
        what,
        path: path.to_owned(),
        source: e,
    };
    let chain = CertificateDer::pem_file_iter(&cert)
        .map_err(|e| pem("the certificate", &cert, e))?
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| pem("the certificate", &cert, e))?;
    if chain.is_empty() {
        return Err(pem(
            "the certificate",
            &cert,
            tokio_rustls::rustls::pki_types::pem::Error::NoItemsFound,
        ));
    }
    let key_der = PrivateKeyDer::from_pem_file(&key).map_err(|e| pem("the key", &key, e))?;
    // ring, not aws-lc: no cmake and a fraction of the build. rustls marks
    // it deprecated for lacking post-quantum key exchange, which a console
    // on a lab's network can do without.
    #[allow(deprecated)]
    let provider = Arc::new(tokio_rustls::rustls::crypto::ring::default_provider());
    let mut config = ServerConfig::builder_with_provider(provider)
        .with_safe_default_protocol_versions()
        .map_err(TlsSetupError::Config)?
        .with_no_client_auth()
        .with_single_cert(chain, key_der)
        .map_err(TlsSetupError::Config)?;
    config.alpn_protocols = vec![b"http/1.1".to_vec()];
    Ok(Arc::new(config))
}

/// A TCP listener whose connections arrive with their TLS handshake done.
pub struct TlsListener {
    ready: mpsc::Receiver<(TlsStream<TcpStream>, SocketAddr)>,
    local: SocketAddr,
}

impl TlsListener {
    /// Accepts on `tcp`, each handshake on its own task of the current
    /// runtime; failed or slow handshakes are logged and dropped.
    pub fn new(tcp: TcpListener, config: Arc<ServerConfig>) -> std::io::Result<Self> {
        let local = tcp.local_addr()?;
        let acceptor = TlsAcceptor::from(config);
        let (tx, ready) = mpsc::channel(READY_BACKLOG);
        tokio::spawn(async move {
            loop {
                let (stream, peer) = match tcp.accept().await {
                    Ok(c) => c,
                    Err(e) => {
                        // Out of descriptors and the like: wait, as axum does.
                        tracing::warn!(error = %e, "console accept failed");
                        tokio::time::sleep(Duration::from_millis(50)).await;
                        continue;
                    }
                };
                let (acceptor, ready) = (acceptor.clone(), tx.clone());
                tokio::spawn(async move {
                    match tokio::time::timeout(HANDSHAKE_TIMEOUT, acceptor.accept(stream)).await {
                        Ok(Ok(tls)) => {
                            let _ = ready.send((tls, peer)).await;
                        }
                        Ok(Err(e)) => {
                            tracing::debug!(%peer, error = %e, "TLS handshake refused");
                        }
                        Err(_) => tracing::debug!(%peer, "TLS handshake timed out"),
                    }
                });
                if tx.is_closed() {
                    return;
                }
            }
        });
        Ok(Self { ready, local })
    }
}

impl axum::serve::Listener for TlsListener {
    type Io = TlsStream<TcpStream>;
    type Addr = SocketAddr;

    async fn accept(&mut self) -> (Self::Io, Self::Addr) {
        match self.ready.recv().await {
            Some(c) => c,
            // The accepting task never ends while this receiver lives.
            None => std::future::pending().await,
        }
    }

    fn local_addr(&self) -> std::io::Result<Self::Addr> {
        Ok(self.local)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_self_signed_certificate_is_made_once_and_kept() {
        let dir = tempfile::tempdir().expect("dir");
        let source = CertificateSource::SelfSigned(dir.path().join("tls"));
        let bind: SocketAddr = "127.0.0.1:8640".parse().expect("addr");
        server_config(&source, bind).expect("made");
        let (cert, key) = source.pem_files(bind).expect("files");
        let first = std::fs::read(&cert).expect("cert");
        server_config(&source, bind).expect("read again");
        assert_eq!(
            std::fs::read(&cert).expect("cert"),
            first,
            "kept, not remade"
        );
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(&key).expect("key").permissions().mode();
        assert_eq!(mode & 0o777, 0o600, "the key is the owner's only");
    }

    #[test]
    fn missing_or_wrong_files_are_named() {
        let dir = tempfile::tempdir().expect("dir");
        let cert = dir.path().join("cert.pem");
        std::fs::write(&cert, "not a certificate").expect("write");
        let source = CertificateSource::Files {
            cert: cert.clone(),
            key: dir.path().join("missing.pem"),
        };
        let bind: SocketAddr = "127.0.0.1:8640".parse().expect("addr");
        let err = server_config(&source, bind).expect_err("refused");
        assert!(err.to_string().contains("cert.pem"), "{err}");
    }
}
