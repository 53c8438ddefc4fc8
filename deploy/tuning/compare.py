#!/usr/bin/env python3
"""Side by side: the mean success (and alignment) across agents of several
`teleop eval` outputs, per operator and gamma, as a markdown table.

    deploy/tuning/compare.py NAME=DIR [NAME=DIR ...]

Each DIR holds an eval.json with the agents' spread (teleop eval --model a,b,c).
"""
import json
import sys


def spread(path):
    with open(f"{path}/eval.json") as f:
        rows = json.load(f)["spread"]
    return {(r["operator"], round(r["gamma"], 2), r["mode"]): r for r in rows}


def cell(r):
    if r is None:
        return "-"
    a = r.get("mean_alignment")
    text = f"{100 * r['mean_success']:.0f}%"
    return f"{text} ({a:.2f})" if a is not None else text


def main(args):
    if not args or any("=" not in a for a in args):
        sys.exit(__doc__)
    runs = [(n, spread(d)) for n, d in (a.split("=", 1) for a in args)]
    keys = []
    for _, rows in runs:
        for k in rows:
            if k not in keys:
                keys.append(k)
    print("| operator | gamma | " + " | ".join(n for n, _ in runs) + " |")
    print("|---|---|" + "---|" * len(runs))
    for op, g, mode in keys:
        label = "agent alone" if mode == "autonomous" else op
        print(f"| {label} | {g:.2f} | " + " | ".join(cell(rows.get((op, g, mode))) for _, rows in runs) + " |")


if __name__ == "__main__":
    main(sys.argv[1:])
