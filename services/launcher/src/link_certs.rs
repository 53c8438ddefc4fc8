//! The two-host link's certificates (`teleop link-certs`): a certificate
//! authority of the link's own and one certificate per host, signed by it,
//! whose common names the link's access control knows the hosts by. Both
//! hosts trust only that authority (mutual TLS), so a machine without one
//! of its certificates cannot join the link.

use std::io::Write as _;
use std::os::unix::fs::OpenOptionsExt as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use teleop_profile::LinkSide;

/// The common name of each host's certificate.
pub fn common_name(side: LinkSide) -> &'static str {
    match side {
        LinkSide::Main => "teleop-link-main",
        LinkSide::Remote => "teleop-link-remote",
    }
}

/// The file stem of each host's certificate and key in the directory.
pub fn stem(side: LinkSide) -> &'static str {
    match side {
        LinkSide::Main => "main",
        LinkSide::Remote => "remote",
    }
}

/// The files one host reads from `link.certificates`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HostCertificates {
    /// The link's authority (both hosts trust it only).
    pub ca: PathBuf,
    /// This host's certificate.
    pub cert: PathBuf,
    /// Its private key.
    pub key: PathBuf,
}

impl HostCertificates {
    /// The files of `side` in `dir` (a relative one from where `teleop
    /// run` started), each checked to be there.
    pub fn of(dir: &Path, side: LinkSide) -> Result<Self> {
        // The link runs in the run directory: it gets absolute paths.
        let dir = &std::path::absolute(dir)
            .with_context(|| format!("link.certificates: {}", dir.display()))?;
        let files = Self {
            ca: dir.join("ca.pem"),
            cert: dir.join(format!("{}.pem", stem(side))),
            key: dir.join(format!("{}.key", stem(side))),
        };
        for f in [&files.ca, &files.cert, &files.key] {
            if !f.is_file() {
                bail!(
                    "link.certificates: {} is missing (make the link's certificates with `teleop link-certs --out {}` \
                     and copy ca.pem, {}.pem and {}.key to this host)",
                    f.display(),
                    dir.display(),
                    stem(side),
                    stem(side)
                );
            }
        }
        Ok(files)
    }
}

/// Writes a new authority and both hosts' certificates into `out`: the
/// main host's names `main_names` (its address on the link, which the
/// other host checks when it connects). Refuses to overwrite.
pub fn generate(out: &Path, main_names: &[String]) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let mut ca_params = rcgen::CertificateParams::new(Vec::<String>::new())?;
    ca_params.is_ca = rcgen::IsCa::Ca(rcgen::BasicConstraints::Constrained(0));
    ca_params
        .distinguished_name
        .push(rcgen::DnType::CommonName, "teleop link authority");
    ca_params.key_usages = vec![
        rcgen::KeyUsagePurpose::KeyCertSign,
        rcgen::KeyUsagePurpose::CrlSign,
    ];
    let ca_key = rcgen::KeyPair::generate()?;
    let ca = rcgen::CertifiedIssuer::self_signed(ca_params, ca_key)?;
    let mut written = Vec::new();
    let mut write = |name: &str, text: &str, mode: u32| -> Result<()> {
        let path = out.join(name);
        let mut f = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .mode(mode)
            .open(&path)
            .with_context(|| format!("writing {} (it must not exist yet)", path.display()))?;
        f.write_all(text.as_bytes())?;
        written.push(path);
        Ok(())
    };
    write("ca.pem", &ca.pem(), 0o644)?;
    for side in [LinkSide::Main, LinkSide::Remote] {
        let names = match side {
            LinkSide::Main => main_names.to_vec(),
            LinkSide::Remote => Vec::new(),
        };
        let mut params = rcgen::CertificateParams::new(names)?;
        params
            .distinguished_name
            .push(rcgen::DnType::CommonName, common_name(side));
        params.extended_key_usages = vec![
            rcgen::ExtendedKeyUsagePurpose::ServerAuth,
            rcgen::ExtendedKeyUsagePurpose::ClientAuth,
        ];
        let key = rcgen::KeyPair::generate()?;
        let cert = params.signed_by(&key, &*ca)?;
        write(&format!("{}.pem", stem(side)), &cert.pem(), 0o644)?;
        write(&format!("{}.key", stem(side)), &key.serialize_pem(), 0o600)?;
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_authority_and_both_hosts_are_written_once_with_private_keys() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().expect("dir");
        let files = generate(dir.path(), &["10.0.0.1".to_owned()]).expect("generated");
        assert_eq!(files.len(), 5);
        for side in [LinkSide::Main, LinkSide::Remote] {
            let host = HostCertificates::of(dir.path(), side).expect("complete");
            let mode = std::fs::metadata(&host.key)
                .expect("key")
                .permissions()
                .mode();
            assert_eq!(mode & 0o777, 0o600, "{}", host.key.display());
        }
        assert!(generate(dir.path(), &[]).is_err(), "never overwritten");
        let empty = tempfile::tempdir().expect("dir");
        let e = HostCertificates::of(empty.path(), LinkSide::Remote)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("ca.pem") && e.contains("teleop link-certs"),
            "{e}"
        );
    }
}
