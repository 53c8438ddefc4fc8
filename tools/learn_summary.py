#!/usr/bin/env python3
"""The rounds of several `teleop learn` lineages as one markdown table.

    python3 tools/learn_summary.py OUT LINEAGES > OUT/summary.md

Reads OUT/lineage-N/learn.json (N = 1..LINEAGES) and prints, per round, the
gammas the lineages collected at, and the mean with the range (min-max) over
the lineages of: the operator's success at the round's gamma, what the
collection cost per success (seconds, hand path) and its ratio to the same
lineage's human-only round 0, the operator's seconds per success in the
evaluation, and the agent alone. Standard library only.
"""

import json
import sys
from pathlib import Path


def spread(values, fmt):
    """`mean (min-max)` of the values that exist, `-` without any."""
    vals = [v for v in values if v is not None]
    if not vals:
        return "-"
    mean = sum(vals) / len(vals)
    if len(vals) == 1:
        return fmt(mean)
    return f"{fmt(mean)} ({fmt(min(vals))}-{fmt(max(vals))})"


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    out, lineages = Path(sys.argv[1]), int(sys.argv[2])
    runs = []
    for i in range(1, lineages + 1):
        path = out / f"lineage-{i}" / "learn.json"
        try:
            runs.append(json.loads(path.read_text()))
        except (OSError, ValueError) as e:
            sys.exit(f"learn_summary: {path}: {e}")
    rounds = min(len(r) for r in runs)
    pct = lambda v: f"{100 * v:.0f}%"
    sec = lambda v: f"{v:.2f}"
    metre = lambda v: f"{v:.3f}"
    ratio = lambda v: f"{v:.2f}x"

    def collection(r, key):
        return r.get("collection", {}).get(key)

    def to_round0(run, k, key):
        base, now = collection(run[0], key), collection(run[k], key)
        return None if base in (None, 0) or now is None else now / base

    print(f"{lineages} lineages; mean (range) over them.\n")
    print(
        "| round | gamma per lineage | operator success | collecting: s / success "
        "| vs round 0 | collecting: hand path / success (m) | vs round 0 "
        "| evaluated: s / success | agent alone |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for k in range(rounds):
        rs = [run[k] for run in runs]
        gammas = ", ".join(
            f"{r['gamma']:.2f}" + ("*" if r.get("held_back") else "") for r in rs
        )
        print(
            "| "
            + " | ".join(
                [
                    str(k),
                    gammas,
                    spread([r["assisted"]["success_rate"] for r in rs], pct),
                    spread([collection(r, "seconds_per_success") for r in rs], sec),
                    spread([to_round0(run, k, "seconds_per_success") for run in runs], ratio),
                    spread([collection(r, "hand_path_per_success_m") for r in rs], metre),
                    spread([to_round0(run, k, "hand_path_per_success_m") for run in runs], ratio),
                    spread([r["assisted"].get("seconds_per_success") for r in rs], sec),
                    spread([r["autonomous"]["success_rate"] for r in rs], pct),
                ]
            )
            + " |"
        )
    print("\n`*`: gamma held back by the validation (the reason is in that lineage's learn.md).")


if __name__ == "__main__":
    main()
