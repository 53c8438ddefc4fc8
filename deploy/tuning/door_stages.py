#!/usr/bin/env python3
"""Where door episodes get to, phase by phase, from the episode files alone
(issue 32): per dataset, the outcome, the operator's phases in order (the
recorder keeps the operator's phase per tick), how every timeout ended, how
close the wrist came to the operator's waiting point below the bar and to
the hook point at it during the first reach, and how often the operator's
smoothed wrist motion points against the executed one.

    deploy/tuning/door_stages.py [--episodes] DIR [DIR ...]

Each DIR is a dataset of hand-articulated episodes (teleop experiment
--dataset). --episodes also prints each episode's phase sequence. Needs
numpy and safetensors (target/lerobot-venv has both). The offsets are the
catalog's 32-value layout (shared-types tasks.rs) and the plan's
HOOK_OFFSET and BELOW (services/operator/src/plans/hand_door.rs).
"""
import glob
import sys

import numpy as np
from safetensors import safe_open
from safetensors.numpy import load_file

PHASES = "reach,rise-in,close,turn,pull,release,retreat".split(",")
WRIST, GRIP, HANDLE = slice(15, 18), slice(18, 21), slice(21, 25)
WRIST_MOTION = slice(22, 25)  # the action's wrist translation (m a tick)
HOOK_OFFSET = np.array([-0.03, 0.0, -0.075])
BELOW = 0.06
SMOOTHING_TICKS = 20  # the moving average of "against": a second at 20 Hz


def rotate(q, v):
    """v turned by the unit quaternion q = (x, y, z, w)."""
    u, w = np.asarray(q[:3], float), float(q[3])
    v = np.asarray(v, float)
    return v + 2 * np.cross(u, np.cross(u, v) + w * v)


def hook_point(grip, handle):
    """The plan's hook point for a grip point and handle orientation (no aim)."""
    bar = rotate(handle, [0.0, 1.0, 0.0])
    door = np.arctan2(bar[0], bar[1])
    c, s = np.cos(-door), np.sin(-door)
    o = HOOK_OFFSET
    return grip + np.array([c * o[0] - s * o[1], s * o[0] + c * o[1], o[2]])


def runs(phases):
    """(phase, ticks) of each stretch of one phase, in order."""
    out, start = [], 0
    for t in range(1, len(phases) + 1):
        if t == len(phases) or phases[t] != phases[start]:
            out.append((PHASES[phases[start]], t - start))
            start = t
    return out


def smoothed(x):
    out, m, a = np.zeros_like(x), np.zeros(x.shape[1]), 1.0 / SMOOTHING_TICKS
    for t in range(len(x)):
        m = (1 - a) * m + a * x[t]
        out[t] = m
    return out


def against(human, command):
    """Per tick: whether the smoothed wrist motions point apart."""
    h, c = smoothed(human[:, WRIST_MOTION]), smoothed(command[:, WRIST_MOTION])
    return np.sum(h * c, axis=1)[SMOOTHING_TICKS:] < 0


def report(path, each):
    n = ok = 0
    timeouts = {"first reach": 0, "a later reach": 0, "elsewhere": 0}
    to_wait, to_hook, opposed = [], [], []
    for f in sorted(glob.glob(path + "/*.safetensors")):
        with safe_open(f, "np") as h:
            meta = h.metadata()
        d = load_file(f)
        n += 1
        ok += meta["outcome"] == "succeeded"
        # 0 is "no phase" in the file; the plan's phases count from 1.
        phases = d["phases"].astype(int) - 1
        seq = runs(phases)
        if meta["outcome"] == "timed-out":
            last = seq[-1][0]
            key = "elsewhere" if last != "reach" else ("first reach" if len(seq) == 1 else "a later reach")
            timeouts[key] += 1
        o = d["observations"]
        first = seq[0][1] if seq[0][0] == "reach" else 0
        if first:
            hooks = np.array([hook_point(o[t, GRIP], o[t, HANDLE]) for t in range(first)])
            wait = hooks - np.array([0.0, 0.0, BELOW])
            to_wait.append(np.linalg.norm(o[:first, WRIST] - wait, axis=1).min())
            to_hook.append(np.linalg.norm(o[:first, WRIST] - hooks, axis=1).min())
        opposed.append(against(d["human_actions"], d["commands"]))
        if each:
            print(f"  {meta['outcome']:10s} " + " ".join(f"{p}:{k}" for p, k in seq))
    if n == 0:
        print(f"{path}: no episodes")
        return
    opposed = np.concatenate(opposed)
    print(f"{path}: {ok}/{n} succeeded; timeouts ending in {timeouts}")
    if to_wait:
        print(
            f"  first reach, closest to the waiting point below the bar (median) {np.median(to_wait) * 1000:.0f} mm,"
            f" to the hook point {np.median(to_hook) * 1000:.0f} mm"
        )
    print(f"  the operator's smoothed wrist motion against the executed one on {opposed.mean():.0%} of ticks")


def main(argv):
    each = "--episodes" in argv
    dirs = [a for a in argv if a != "--episodes"]
    if not dirs:
        sys.exit(__doc__)
    for path in dirs:
        report(path, each)


if __name__ == "__main__":
    main(sys.argv[1:])
