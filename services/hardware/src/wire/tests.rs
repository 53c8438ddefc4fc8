use super::*;
use crate::validate::DropReason;
use teleop_kinematics::panda::HOME;

fn command() -> JointCommand {
    JointCommand {
        header: Header {
            session: 7,
            flags: FLAG_SETPOINT,
            seq: 42,
            send_time_ns: 123_456_789,
        },
        episode_seed: 0,
        action: [0.01, -0.02, 0.03, -0.04, 0.05, -0.06, 0.07, -0.001],
    }
}

fn state() -> JointState {
    JointState {
        header: Header {
            session: 7,
            flags: FLAG_SAFETY_STOP,
            seq: 9,
            send_time_ns: 5,
        },
        command_seq: 42,
        command_send_time_ns: 123_456_789,
        episode_seed: u64::MAX - 3,
        episode_tick: 17,
        reset_count: 2,
        status: WireStatus::Succeeded,
        q: HOME.map(|q| q as f32),
        qd: [0.1, -0.2, 0.3, -0.4, 0.5, -0.6, 0.7],
        gripper_width: 0.08,
        tcp_position: [0.3, 0.0, 0.48],
        tcp_orientation: [1.0, 0.0, 0.0, 0.0],
        flange_position: [0.3, 0.0, 0.58],
        observation: core::array::from_fn(|i| i as f32 * 0.01 - 0.1),
    }
}

fn reason(bytes: &[u8]) -> DropReason {
    DropReason::from(&decode(bytes).expect_err("must be rejected"))
}

#[test]
fn sizes_and_offsets_are_the_documented_ones() {
    let c = command().encode();
    assert_eq!(c.len(), 72);
    assert_eq!(&c[0..4], b"TLRC");
    assert_eq!(u16::from_le_bytes([c[4], c[5]]), VERSION);
    assert_eq!(u16::from_le_bytes([c[6], c[7]]), 1);
    assert_eq!(u64::from_le_bytes(get_bytes(&c, 16)), 42);
    assert_eq!(f32::from_le_bytes(get_bytes(&c, 40 + 7 * 4)), -0.001);
    let s = state().encode();
    assert_eq!(s.len(), 288);
    assert_eq!(u16::from_le_bytes([s[6], s[7]]), 2);
    assert_eq!(u32::from_le_bytes(get_bytes(&s, 72)), 3);
    assert_eq!(f32::from_le_bytes(get_bytes(&s, 136)), 0.08);
    assert_eq!(f32::from_le_bytes(get_bytes(&s, 180 + 26 * 4)), 0.16);
    assert_eq!(
        TASK_GRIPPER_PICK_PLACE,
        shared_types::TaskId::GripperPickPlace as u32
    );
    assert_eq!(
        OBS_DIM,
        shared_types::TaskId::GripperPickPlace
            .spec()
            .observation_dim
    );
}

#[test]
fn both_kinds_round_trip() {
    assert_eq!(decode(&command().encode()), Ok(Packet::Command(command())));
    let reset = JointCommand {
        header: Header {
            flags: FLAG_RESET,
            ..command().header
        },
        episode_seed: 99,
        action: [0.0; ACTION_DIM],
    };
    let Ok(Packet::Command(back)) = decode(&reset.encode()) else {
        panic!("reset decodes")
    };
    assert!(back.is_reset() && !back.has_setpoint() && back.episode_seed == 99);
    let attach = JointCommand {
        header: Header {
            flags: FLAG_ATTACH,
            ..reset.header
        },
        ..reset
    };
    let Ok(Packet::Command(back)) = decode(&attach.encode()) else {
        panic!("attach decodes")
    };
    assert!(back.is_attach() && back.opens_session() && !back.is_reset());
    let Ok(Packet::State(s)) = decode(&state().encode()) else {
        panic!("state decodes")
    };
    assert_eq!(s, state());
    assert!(s.safety_stop());
}

#[test]
fn size_magic_version_and_kind_are_checked_in_order() {
    let good = state().encode();
    assert_eq!(reason(&[]), DropReason::Size);
    assert_eq!(reason(&good[..HEADER_SIZE - 1]), DropReason::Size);
    assert_eq!(reason(&good[..STATE_SIZE - 1]), DropReason::Size);
    let mut long = good.to_vec();
    long.push(0);
    assert_eq!(reason(&long), DropReason::Size);
    // A command-sized state is a size error, not a misread state.
    assert_eq!(reason(&good[..COMMAND_SIZE]), DropReason::Size);

    let mut b = good;
    b[0] ^= 0xff;
    assert_eq!(reason(&b), DropReason::Magic);
    let mut b = good;
    b[4] = 2;
    assert_eq!(decode(&b), Err(WireError::Version(2)));
    let mut b = good;
    b[6] = 9;
    assert_eq!(decode(&b), Err(WireError::Kind(9)));
}

#[test]
fn non_finite_values_are_rejected_anywhere() {
    for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
        for i in 0..ACTION_DIM {
            let mut c = command();
            c.action[i] = bad;
            assert_eq!(reason(&c.encode()), DropReason::NonFinite, "action {i}");
        }
        let fields: [fn(&mut JointState, f32); 7] = [
            |s, v| s.q[3] = v,
            |s, v| s.qd[6] = v,
            |s, v| s.gripper_width = v,
            |s, v| s.tcp_position[2] = v,
            |s, v| s.tcp_orientation[0] = v,
            |s, v| s.flange_position[1] = v,
            |s, v| s.observation[26] = v,
        ];
        for (k, set) in fields.iter().enumerate() {
            let mut s = state();
            set(&mut s, bad);
            assert_eq!(
                reason(&s.encode()),
                DropReason::NonFinite,
                "state field {k}"
            );
        }
    }
}

#[test]
fn implausible_values_are_out_of_range() {
    let mut c = command();
    c.action[2] = 3.2;
    assert_eq!(reason(&c.encode()), DropReason::OutOfRange);
    let mut c = command();
    c.action[7] = -0.09;
    assert_eq!(reason(&c.encode()), DropReason::OutOfRange);
    for flags in [
        FLAG_RESET | FLAG_SETPOINT,
        FLAG_RESET | FLAG_ATTACH,
        FLAG_SETPOINT | FLAG_ATTACH,
        8,
        0x8000_0000,
    ] {
        let mut c = command();
        c.header.flags = flags;
        assert_eq!(reason(&c.encode()), DropReason::OutOfRange, "flags {flags}");
    }

    let fields: [fn(&mut JointState); 9] = [
        |s| s.q[0] = (Q_MAX[0] + 0.2) as f32,
        |s| s.q[3] = (Q_MIN[3] - 0.2) as f32,
        |s| s.qd[1] = 7.0,
        |s| s.gripper_width = 0.1,
        |s| s.gripper_width = -0.01,
        |s| s.tcp_position[0] = 11.0,
        |s| s.tcp_orientation = [0.5, 0.0, 0.0, 0.5],
        |s| s.observation[4] = -12.0,
        |s| s.header.flags = 2,
    ];
    for (k, set) in fields.iter().enumerate() {
        let mut s = state();
        set(&mut s);
        assert_eq!(
            reason(&s.encode()),
            DropReason::OutOfRange,
            "state case {k}"
        );
    }
    // Fields the encoder always writes right: status, task, reserved.
    for (at, value) in [(68, 3u32), (72, 0), (76, 1)] {
        let mut b = state().encode();
        b[at..at + 4].copy_from_slice(&value.to_le_bytes());
        assert_eq!(reason(&b), DropReason::OutOfRange, "offset {at}");
    }
}

#[test]
fn random_bytes_never_panic_the_decoder() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    for _ in 0..20_000 {
        let len = rng.random_range(0..400);
        let mut b: Vec<u8> = (0..len).map(|_| rng.random()).collect();
        // Half of them with a valid magic and version, to reach the body.
        if len >= HEADER_SIZE && rng.random::<bool>() {
            b[..8].copy_from_slice(&state().encode()[..8]);
        }
        let _ = decode(&b);
    }
}
