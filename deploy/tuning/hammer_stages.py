#!/usr/bin/env python3
"""Where hammer episodes get to, stage by stage, from the episode files alone
(issue 32, item 6): the grasp (where the wrist is, relative to the hammer's
face, when the fingers close), the lift, the carry over the nail, the blows
(speed just before the face meets the nail, aim, depth per blow), the
commanded wrist speed while the face is over the nail, and what was at the
nail when it sank.

    deploy/tuning/hammer_stages.py DIR [DIR ...]

Each DIR is a dataset of hand-tool-use episodes (teleop experiment
--dataset). Needs numpy and safetensors (target/lerobot-venv has both).
The offsets below are the catalog's 32-value layout (shared-types tasks.rs).
"""
import glob
import sys

import numpy as np
from safetensors import safe_open
from safetensors.numpy import load_file

TIPS, WRIST, FACE, NAIL = slice(0, 15), slice(15, 18), slice(18, 21), slice(25, 28)
WRIST_Z_ACTION = 24
# The plan's grasp: the wrist this far from the face (GRASP_OFFSET, GRIP_HEIGHT).
PLANNED_GRASP = np.array([-0.035, 0.08, 0.085])
CLOSED = 0.35  # mean finger joint (rad) past which the wrap has closed


def episodes(path):
    for f in sorted(glob.glob(path + "/*.safetensors")):
        with safe_open(f, "np") as h:
            meta = h.metadata()
        yield load_file(f), meta


def stages(path):
    n = ok = lifted = over = 0
    grasp_err, speeds, misses, gains, over_vz, sank_by_hand = [], [], [], [], [], 0
    sank = 0
    for d, meta in episodes(path):
        n += 1
        ok += meta["outcome"] == "succeeded"
        o, cmd, q = d["observations"], d["commands"], d["robot_states"][:, :22]
        hz = float(meta["rate_hz"])
        face, nail, wrist = o[:, FACE], o[:, NAIL], o[:, WRIST]
        up = face[:, 2] > 0.04
        lifted += bool(up.any())
        dxy = np.linalg.norm(face[:, :2] - nail[:, :2], axis=1)
        gap = face[:, 2] - nail[:, 2]
        over += bool((up & (dxy < 0.02)).any())
        closed = np.where(q.mean(1) > CLOSED)[0]
        if len(closed):
            t = closed[0]
            grasp_err.append(np.linalg.norm(wrist[t] - face[t] - PLANNED_GRASP))
        vz = np.diff(face[:, 2]) * hz
        for t in range(1, len(o) - 3):
            if gap[t - 1] > 0.01 and gap[t] < 0.01 and vz[t - 1] < -0.05 and dxy[t] < 0.03:
                speeds.append(-vz[t - 1])
                misses.append(dxy[t])
                gains.append(nail[t - 1, 2] - nail[t + 3, 2])
        sel = (dxy < 0.02) & (gap > 0.005) & (gap < 0.07)
        over_vz.extend(cmd[sel, WRIST_Z_ACTION])
        sinks = np.where(np.diff(nail[:, 2]) < -0.0005)[0] + 1
        if len(sinks):
            sank += 1
            tip = np.min(np.linalg.norm(o[sinks, TIPS].reshape(-1, 5, 3) - nail[sinks][:, None], axis=2), axis=1)
            face_far = np.linalg.norm(face[sinks] - nail[sinks], axis=1) > 0.05
            sank_by_hand += bool(np.median(face_far & (tip < 0.05)) > 0.5)
    g, s, m, a, v = map(np.array, (grasp_err, speeds, misses, gains, over_vz))
    def med(x, k=1.0, digits=1):
        return f"{k * np.median(x):.{digits}f}" if len(x) else "-"

    print(f"{path}: {n} episodes, {ok} succeeded; lifted {lifted}, face over the nail {over}; "
          f"grasp |error| median {med(g, 1000)} mm (within 15 mm {np.mean(g < 0.015) if len(g) else 0:.2f}); "
          f"{len(s)} blows: speed {med(s, digits=2)} m/s, aim miss {med(m, 1000)} mm, depth {med(a, 1000)} mm median / "
          f"{1000 * a.mean() if len(a) else 0:.1f} mean; over the nail the wrist moves down >= 2 cm/tick on "
          f"{np.mean(v <= -0.02) if len(v) else 0:.2f} of ticks, down at all on {np.mean(v < -0.002) if len(v) else 0:.2f}; "
          f"nail sank in {sank}, by the hand (hammer > 5 cm away) in {sank_by_hand}")


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    for p in sys.argv[1:]:
        stages(p)
