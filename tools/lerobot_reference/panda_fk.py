"""Forward kinematics of the Panda in numpy, mirroring
services/kinematics (panda.rs: JOINT_ORIGINS, FLANGE_OFFSET_Z, HAND_YAW,
TCP_OFFSET_Z; fk.rs: chain). The evaluation operator checks it against the
driver's measured TCP (`RobotState.tcp_position` / `tcp_orientation`, which
the Rust FK computes) on every observation.
"""

import math

import numpy as np

DOF = 7

# (translation in the parent frame (m), rotation about the parent's x (rad)),
# link1..link7: services/kinematics/src/panda.rs JOINT_ORIGINS.
JOINT_ORIGINS = (
    ((0.0, 0.0, 0.333), 0.0),
    ((0.0, 0.0, 0.0), -math.pi / 2),
    ((0.0, -0.316, 0.0), math.pi / 2),
    ((0.0825, 0.0, 0.0), math.pi / 2),
    ((-0.0825, 0.384, 0.0), -math.pi / 2),
    ((0.0, 0.0, 0.0), math.pi / 2),
    ((0.088, 0.0, 0.0), math.pi / 2),
)
FLANGE_OFFSET_Z = 0.107
HAND_YAW = -math.pi / 4
TCP_OFFSET_Z = 0.1034
FINGER_TRAVEL = 0.04
GRIPPER_MAX_WIDTH = 2.0 * FINGER_TRAVEL
"""panda.rs GRIPPER_MAX_WIDTH (m): ik-blend's width target is (1 - grip) x this."""

# Exact (cos, sin) of the right angles, as fk.rs ROT_X_COS_SIN.
_ROT_X = tuple((round(math.cos(a)), round(math.sin(a))) for _, a in JOINT_ORIGINS)
_HAND = (math.sqrt(0.5), -math.sqrt(0.5))


def _rz(c: float, s: float) -> np.ndarray:
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rx(c: float, s: float) -> np.ndarray:
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def tcp_pose(q) -> tuple:
    """Base-to-TCP pose at joint angles ``q`` (7, rad): (position (3,),
    rotation matrix (3, 3))."""
    q = np.asarray(q, dtype=np.float64)
    r = np.eye(3)
    p = np.zeros(3)
    for i, (t, _) in enumerate(JOINT_ORIGINS):
        p = p + r @ np.asarray(t)
        ca, sa = _ROT_X[i]
        r = r @ _rx(ca, sa) @ _rz(math.cos(q[i]), math.sin(q[i]))
    tcp_rot = r @ _rz(*_HAND)
    tcp_pos = p + r[:, 2] * (FLANGE_OFFSET_Z + TCP_OFFSET_Z)
    return tcp_pos, tcp_rot


def quaternion(r: np.ndarray) -> np.ndarray:
    """Unit quaternion (x, y, z, w) of rotation matrix ``r`` (w >= 0)."""
    m = r
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0.0:
        s = math.sqrt(tr + 1.0) * 2.0
        w, x, y, z = 0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2]) * 2.0
        w, x, y, z = (m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s
    elif m[1, 1] > m[2, 2]:
        s = math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2]) * 2.0
        w, x, y, z = (m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s
    else:
        s = math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1]) * 2.0
        w, x, y, z = (m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s
    quat = np.array([x, y, z, w])
    quat /= np.linalg.norm(quat)
    return -quat if quat[3] < 0 else quat


def quaternion_angle(a, b) -> float:
    """Angle (rad) between the rotations of unit quaternions ``a`` and ``b``
    (x, y, z, w), from the relative rotation's vector part (no acos, so
    float32 inputs do not round a tiny angle up to milliradians)."""
    ax, ay, az, aw = (float(v) for v in a)
    bx, by, bz, bw = (float(v) for v in b)
    # conj(a) * b
    w = aw * bw + ax * bx + ay * by + az * bz
    x = aw * bx - ax * bw - ay * bz + az * by
    y = aw * by + ax * bz - ay * bw - az * bx
    z = aw * bz - ax * by + ay * bx - az * bw
    return 2.0 * math.atan2(math.sqrt(x * x + y * y + z * z), abs(w))


HOME = (0.0, 0.0, 0.0, -1.5708, 0.0, 1.5708, -0.7854)

if __name__ == "__main__":
    pos, rot = tcp_pose(HOME)
    print("HOME TCP", pos, quaternion(rot))
