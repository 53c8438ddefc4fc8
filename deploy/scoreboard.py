#!/usr/bin/env python3
"""Issue 32's targets, read off every committed measurement.

    python3 deploy/scoreboard.py [RESULTS_DIR] > docs/results/scoreboard.md

Reads RESULTS_DIR/<name>/eval.json and measure.json (the test-seed runs of
deploy/measure.sh; tuning/ and bench/ are skipped) and prints two markdown
tables: the skilled held-out persona alone and at each gamma (the target:
within 5 points of alone), and each weak operator (noisy and laggy pilots,
the unskilled operator) alone, at its best gamma, and whether the team
beats both the operator alone and the agents alone there (the mean margin
over the better of the two, from eval.json's spread). Nothing is computed
that eval.json does not hold; the gamma mode is the directory's suffix
(-adaptive, -confidence; otherwise fixed), as deploy/measure.sh names them.
BC-blending runs (`POLICY=bc deploy/measure.sh`, measure.json's "policy")
are a baseline, not the assist: they are left out of those two tables and
set, in a third (the paper's Fig. 1), against the diffusion runs of the
same name without "-bc" in each gamma mode (the target: the diffusion
assist at least as good as BC blending at every gamma on at least 4 of 6
tasks).
"""

import json
import sys
from pathlib import Path

# The weak operators, in the tables' order: the noisy and laggy pilots (any
# rate: `noisy-0.4`, `noisy-0.8`, ...) and the unskilled operator.
WEAK_KINDS = ("noisy", "laggy", "unskilled")


def weak_operators(evaluation):
    def kind(op):
        return op.split("-")[0]

    ops = {
        s["operator"] for s in evaluation["spread"]
        if s["operator"] == "unskilled" or s["operator"].startswith(("noisy-", "laggy-"))
    }
    return sorted(ops, key=lambda op: (WEAK_KINDS.index(kind(op)), op))
SKILLED = "held-out"


def pct(x):
    return "-" if x is None else f"{round(100 * x)}%"


def mode_of(name, measure):
    if name.endswith("-confidence-release"):
        return f"confidence, release {measure.get('confidence_release_s', '?')} s"
    if name.endswith("-adaptive-release"):
        return f"adaptive, release {measure.get('adaptive_release_s', '?')} s"
    for suffix in ("adaptive", "confidence"):
        if name.endswith("-" + suffix):
            return suffix
    return "fixed"


def is_bc(measure):
    return measure.get("policy") == "bc"


def load(results):
    runs = []
    for eval_path in sorted(results.glob("*/eval.json")):
        run_dir = eval_path.parent
        if run_dir.name in ("tuning", "bench"):
            continue
        evaluation = json.loads(eval_path.read_text())
        if evaluation.get("seed_set") != "test":
            continue
        measure_path = run_dir / "measure.json"
        measure = json.loads(measure_path.read_text()) if measure_path.exists() else {}
        runs.append((run_dir.name, evaluation, measure))
    return runs


def cells(evaluation, mode, operator):
    return {
        round(s["gamma"], 2): s
        for s in evaluation["spread"]
        if s["mode"] == mode and s["operator"] == operator
    }


def alone(evaluation, operator):
    human = cells(evaluation, "human", operator)
    return human[0.0]["mean_success"] if 0.0 in human else None


def agents_alone(evaluation):
    auto = [s for s in evaluation["spread"] if s["mode"] == "autonomous"]
    return auto[0]["mean_success"] if auto else None


def describe(name, evaluation, measure):
    quick = " (quick)" if measure.get("quick") else ""
    commit = str(measure.get("commit", "?"))[:7]
    return (
        f"`{name}`{quick}",
        commit,
        evaluation["task"],
        f"{evaluation['rate_hz']:g} Hz",
        mode_of(name, measure),
    )


def skilled_table(runs):
    gammas = sorted(
        {g for _, e, _ in runs for g in cells(e, "shared", SKILLED)}
    )
    head = ["results", "commit", "task", "rate", "gamma mode", "alone"]
    head += [f"at {g:g}" for g in gammas]
    head += ["worst loss", "within 5 pts"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name, e, m in runs:
        base = alone(e, SKILLED)
        shared = cells(e, "shared", SKILLED)
        if base is None or not shared:
            continue
        losses = [base - s["mean_success"] for s in shared.values()]
        worst = max(losses)
        row = list(describe(name, e, m)) + [pct(base)]
        row += [pct(shared[g]["mean_success"]) if g in shared else "-" for g in gammas]
        row += [f"{round(100 * worst)} pts", "yes" if worst <= 0.05 + 1e-9 else "no"]
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)


def weak_table(runs):
    head = [
        "results", "commit", "task", "rate", "gamma mode", "operator", "alone",
        "best shared (gamma)", "gain (+30 target)", "agents alone", "team beats both",
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    beats = {}
    for name, e, m in runs:
        agents = agents_alone(e)
        for op in weak_operators(e):
            base = alone(e, op)
            shared = cells(e, "shared", op)
            if base is None or not shared:
                continue
            best = max(shared.values(), key=lambda s: (s["mean_success"], -s["gamma"]))
            team = best.get("team") or {}
            margin = team.get("mean_margin")
            wins = margin is not None and margin > 0
            if wins:
                beats.setdefault(e["task"], set()).add(f"{op} ({mode_of(name, m)})")
            row = list(describe(name, e, m)) + [
                op,
                pct(base),
                f"{pct(best['mean_success'])} ({best['gamma']:g})",
                f"{round(100 * (best['mean_success'] - base)):+d} pts"
                + (" (met)" if best["mean_success"] - base >= 0.30 - 1e-9 else ""),
                pct(agents),
                "-" if margin is None else f"{'yes' if wins else 'no'} ({round(100 * margin):+d} pts)",
            ]
            lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines), beats


def fig1_table(runs):
    """Each BC run beside the diffusion runs of the same name without "-bc"
    (every gamma mode): per gamma, every operator both measured, and
    whether the diffusion assist's mean over them is at least BC
    blending's."""
    by_name = {name: (e, m) for name, e, m in runs}
    head = ["task", "BC run (commit)", "diffusion run (commit)", "gamma mode", "gamma"]
    head += ["operators", "diffusion", "BC blending", "diffusion at least as good"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    verdicts = {}
    for name, bc, bc_m in runs:
        if not is_bc(bc_m) or not name.endswith("-bc"):
            continue
        base = name[: -len("-bc")]
        for suffix in ("", "-adaptive", "-adaptive-release", "-confidence", "-confidence-release"):
            if base + suffix not in by_name or is_bc(by_name[base + suffix][1]):
                continue
            diff, diff_m = by_name[base + suffix]
            mode = mode_of(base + suffix, diff_m)
            ops = [
                op for op in [SKILLED] + weak_operators(bc)
                if cells(bc, "shared", op) and cells(diff, "shared", op)
            ]
            gammas = sorted(set.intersection(*(
                set(cells(bc, "shared", op)) & set(cells(diff, "shared", op)) for op in ops
            ))) if ops else []
            holds = []
            for g in gammas:
                d = sum(cells(diff, "shared", op)[g]["mean_success"] for op in ops) / len(ops)
                b = sum(cells(bc, "shared", op)[g]["mean_success"] for op in ops) / len(ops)
                holds.append(d >= b - 1e-9)
                lines.append("| " + " | ".join([
                    bc["task"],
                    f"`{name}` ({str(bc_m.get('commit', '?'))[:7]})",
                    f"`{base + suffix}` ({str(diff_m.get('commit', '?'))[:7]})",
                    mode,
                    f"{g:g}",
                    ", ".join(ops),
                    pct(d),
                    pct(b),
                    f"{'yes' if holds[-1] else 'no'} ({round(100 * (d - b)):+d} pts)",
                ]) + " |")
            if holds:
                verdicts.setdefault(bc["task"], {})[mode] = all(holds)
    return "\n".join(lines), verdicts


def main():
    results = Path(sys.argv[1] if len(sys.argv) > 1 else "docs/results")
    every = load(results)
    if not every:
        sys.exit(f"scoreboard: no test-seed eval.json under {results}")
    runs = [r for r in every if not is_bc(r[2])]
    weak, beats = weak_table(runs)
    tasks = sorted({e["task"] for _, e, _ in runs})
    print("# Issue 32's targets on every committed test-seed measurement\n")
    print("Made by `python3 deploy/scoreboard.py > docs/results/scoreboard.md` from")
    print("each `docs/results/<name>/eval.json`; each row is three agents' mean.\n")
    print("## The skilled held-out persona (target: within 5 points of alone)\n")
    print(skilled_table(runs))
    print("\n## The weak operators (target: alone + 30 points; the team beats both alone)\n")
    print(weak)
    print(
        f"\nTasks where some weak operator's team beats both alone, in some gamma mode: "
        f"{len(beats)} of {len(tasks)}"
    )
    for task in tasks:
        print(f"- {task}: {', '.join(sorted(beats[task])) if task in beats else 'none'}")
    fig1, verdicts = fig1_table(every)
    print("\n## The diffusion assist against BC blending (the paper's Fig. 1; target: at least as good at every gamma on 4 of 6 tasks)\n")
    print("Per gamma, the mean shared success over the operators both runs measured;")
    print("the BC policies are trained on the same data as the diffusion agents and")
    print("blend at a fixed gamma; the diffusion assist in each gamma mode measured")
    print("(the paper's Fig. 1 is fixed gamma; otherwise gamma is the ceiling).\n")
    print(fig1)
    fixed = sorted(t for t, modes in verdicts.items() if modes.get("fixed"))
    some = sorted(t for t, modes in verdicts.items() if any(modes.values()))
    print(
        f"\nTasks where the diffusion assist is at least as good at every gamma: "
        f"{len(fixed)} of {len(tasks)} with fixed gamma, {len(some)} of {len(tasks)} in some "
        f"gamma mode ({len(verdicts)} measured with BC blending)"
    )
    for task in tasks:
        if task not in verdicts:
            print(f"- {task}: not measured")
            continue
        modes = verdicts[task]
        print(f"- {task}: " + ", ".join(
            f"{m} {'yes' if ok else 'no'}" for m, ok in modes.items()
        ))

if __name__ == "__main__":
    main()
