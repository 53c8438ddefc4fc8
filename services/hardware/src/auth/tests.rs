use std::os::unix::fs::PermissionsExt;

use super::*;
use crate::wire::{Header, JointCommand, Packet, decode};

fn command(seq: u64) -> JointCommand {
    JointCommand {
        header: Header {
            session: 7,
            flags: crate::wire::FLAG_SETPOINT,
            seq,
            send_time_ns: 11,
        },
        episode_seed: 3,
        action: [0.01; 8],
    }
}

fn key(byte: u8) -> LinkKey {
    LinkKey::from_bytes(&[byte; KEY_SIZE])
}

#[test]
fn a_sealed_datagram_opens_to_the_same_packet() {
    let framing = Framing::authenticated(key(1));
    let mut out = [0u8; MAX_DATAGRAM];
    let plain = command(5).encode();
    let mut sent = framing.seal(&plain, &mut out).to_vec();
    assert_eq!(sent.len(), plain.len() + TAG_SIZE);
    let opened = framing.open(&mut sent).expect("valid tag");
    assert_eq!(opened, &plain[..]);
    match decode(opened) {
        Ok(Packet::Command(c)) => assert_eq!(c, command(5)),
        other => panic!("{other:?}"),
    }
}

#[test]
fn any_changed_byte_or_another_key_is_refused() {
    let framing = Framing::authenticated(key(1));
    let mut out = [0u8; MAX_DATAGRAM];
    let sent = framing.seal(&command(5).encode(), &mut out).to_vec();
    for i in 0..sent.len() {
        let mut forged = sent.clone();
        forged[i] ^= 0x01;
        match framing.open(&mut forged) {
            // Without the magic it is no datagram of ours: the decoder
            // refuses it for that.
            Ok(rest) if i < 4 => assert!(decode(rest).is_err(), "byte {i}"),
            other => assert_eq!(other, Err(DropReason::Auth), "byte {i}"),
        }
    }
    let mut other = sent.clone();
    assert_eq!(
        Framing::authenticated(key(2)).open(&mut other),
        Err(DropReason::Auth)
    );
    // A plain datagram to a keyed end, and a keyed one to a plain end.
    let mut plain = command(5).encode().to_vec();
    assert_eq!(framing.open(&mut plain), Err(DropReason::Auth));
    let mut keyed = sent.clone();
    assert_eq!(Framing::plain().open(&mut keyed), Err(DropReason::Auth));
    // Without a key, plain datagrams pass through unchanged.
    let mut plain = command(5).encode().to_vec();
    assert_eq!(
        Framing::plain().open(&mut plain).map(<[u8]>::to_vec),
        Ok(command(5).encode().to_vec())
    );
}

#[test]
fn key_files_must_be_private_and_hold_64_hex_digits() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let path = dir.path().join("link.key");
    let write = |text: &str, mode: u32| {
        std::fs::write(&path, text).expect("write");
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(mode)).expect("chmod");
    };
    let hex = "01".repeat(KEY_SIZE);
    write(&format!("{hex}\n"), 0o600);
    assert_eq!(LinkKey::load(&path).expect("private key"), key(1));
    write(&hex, 0o644);
    let e = LinkKey::load(&path).expect_err("world-readable");
    assert!(
        matches!(e, KeyError::Permissions { mode: 0o644, .. }),
        "{e}"
    );
    write(&hex, 0o640);
    assert!(matches!(
        LinkKey::load(&path),
        Err(KeyError::Permissions { .. })
    ));
    write(&hex[..60], 0o600);
    assert!(matches!(LinkKey::load(&path), Err(KeyError::Format { .. })));
    write(&format!("zz{}", &hex[2..]), 0o400);
    assert!(matches!(LinkKey::load(&path), Err(KeyError::Format { .. })));
    let e = LinkKey::load(&dir.path().join("missing")).expect_err("missing");
    assert!(e.to_string().contains("missing"), "{e}");
    assert_eq!(format!("{:?}", key(1)), "LinkKey(..)");
}
