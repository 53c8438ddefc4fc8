"""Writes the LeRobot reference row's results (deploy/lerobot-reference.sh):
LeRobot's diffusion policy alone and our diffusion agent alone, trained on
the same demonstrations and evaluated on the same test seeds, with Wilson
95% intervals, into OUT/lerobot-reference.{json,md}.

Reads WORK (the script's work directory): config.json (what the script
ran), times.tsv (each step's wall time), for each training seed S:
lerobot-eval-S/operate.json and the run's summary.json (the launcher's
per-episode outcomes: the count reported), agent-eval-S/eval.json (teleop
eval's cells).
"""

import argparse
import glob
import json
import math
import re
from pathlib import Path


def wilson(successes: int, n: int, z: float = 1.96) -> tuple:
    if n == 0:
        return (0.0, 0.0)
    p = successes / n
    d = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / d
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return (max(0.0, centre - half), min(1.0, centre + half))


def cell(successes: int, n: int) -> dict:
    lo, hi = wilson(successes, n)
    return {
        "successes": successes,
        "episodes": n,
        "success_rate": successes / n if n else 0.0,
        "ci95_low": lo,
        "ci95_high": hi,
    }


def fmt(c: dict) -> str:
    return (
        f"{c['successes']}/{c['episodes']} = {100 * c['success_rate']:.0f}%"
        f" ({100 * c['ci95_low']:.0f}-{100 * c['ci95_high']:.0f}%)"
    )


def spread(rates: list) -> dict:
    m = sum(rates) / len(rates)
    sd = math.sqrt(sum((r - m) ** 2 for r in rates) / (len(rates) - 1)) if len(rates) > 1 else 0.0
    return {"mean": m, "std": sd, "min": min(rates), "max": max(rates), "agents": len(rates)}


def final_loss(log: Path):
    """The last loss lerobot-train logged (its "step:N ... loss:X" lines)."""
    if not log.exists():
        return None
    losses = re.findall(r"step:(\S+) .*?loss:([0-9.]+)", log.read_text(errors="replace"))
    return {"step": losses[-1][0], "loss": float(losses[-1][1])} if losses else None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--work", required=True)
    parser.add_argument("--out", required=True)
    args = parser.parse_args()
    work, out = Path(args.work), Path(args.out)
    config = json.loads((work / "config.json").read_text())
    times = {}
    if (work / "times.tsv").exists():
        for line in (work / "times.tsv").read_text().splitlines():
            name, seconds = line.split("\t")
            times[name] = int(seconds)

    lerobot, ours, human = [], [], None
    for seed in config["seeds"]:
        op = json.loads((work / f"lerobot-eval-{seed}" / "operate.json").read_text())
        summaries = glob.glob(str(work / f"runs-lerobot-eval-{seed}" / "*" / "summary.json"))
        if len(summaries) != 1:
            raise SystemExit(f"summarize: {len(summaries)} runs under runs-lerobot-eval-{seed}, not 1")
        summary = json.loads(Path(summaries[0]).read_text())
        episodes = [e for e in summary["episodes"] if e["outcome"] != "aborted"]
        won = sum(1 for e in episodes if e["outcome"] == "succeeded")
        if won != op["successes"] or len(episodes) != op["episodes"]:
            raise SystemExit(
                f"summarize: seed {seed}: the run's summary says {won}/{len(episodes)},"
                f" the operator saw {op['successes']}/{op['episodes']}"
            )
        row = cell(won, len(episodes))
        per = op.get("per_episode", [])
        prog = None
        if per and all("closest_tcp_to_cube_m" in e for e in per):
            closest = sorted(e["closest_tcp_to_cube_m"] for e in per)
            prog = {
                "episodes": len(per),
                "tcp_within_2cm_of_cube": sum(1 for e in per if e["closest_tcp_to_cube_m"] < 0.02),
                "cube_lifted_2cm": sum(1 for e in per if e["highest_cube_rise_m"] > 0.02),
                "median_closest_tcp_to_cube_m": closest[len(closest) // 2],
                "per_episode": [
                    {k: e[k] for k in ("episode", "outcome", "closest_tcp_to_cube_m", "highest_cube_rise_m", "last_cube_to_target_m")}
                    for e in per
                ],
            }
        row.update(
            {
                "training_seed": seed,
                "progress": prog,
                "episode_seeds": [e["seed"] for e in episodes],
                "outcomes": [e["outcome"] for e in episodes],
                "steps": [e["steps"] for e in episodes],
                "eval_wall_s": op["wall_s"],
                "inference_s": op["inference_s"],
                "num_inference_steps": op["num_inference_steps"],
                "fk_check": op["fk_check"],
                "ik_round_trip": op["ik_round_trip"],
                "train_wall_s": times.get(f"lerobot-train-{seed}"),
                "final_train_loss": final_loss(work / "logs" / f"lerobot-train-{seed}.log"),
            }
        )
        lerobot.append(row)
        ev = json.loads((work / f"agent-eval-{seed}" / "eval.json").read_text())
        auto = [c for c in ev["cells"] if c["mode"] == "autonomous"]
        if len(auto) != 1 or ev["seed"] != config["test_run_seed"]:
            raise SystemExit(f"summarize: agent-eval-{seed} is not one autonomous cell on the test seed")
        a = auto[0]
        row = cell(a["successes"], a["episodes"])
        row.update(
            {
                "training_seed": seed,
                "ticks_per_success": a["ticks_per_success"],
                "eval_wall_s": a["wall_s"],
                "train_wall_s": times.get(f"agent-train-{seed}"),
            }
        )
        ours.append(row)
        if human is None:
            h = [c for c in ev["cells"] if c["mode"] == "human"]
            if h:
                human = cell(h[0]["successes"], h[0]["episodes"])
                human["operator"] = h[0]["operator"]
                human["ticks_per_success"] = h[0]["ticks_per_success"]

    # Our agents of training seeds with no LeRobot model beside them (a
    # LeRobot training left out for time): reported apart, not pooled.
    extra = []
    for path in sorted(work.glob("agent-eval-*/eval.json")):
        seed = int(path.parent.name.rsplit("-", 1)[1])
        if seed in config["seeds"]:
            continue
        ev = json.loads(path.read_text())
        auto = [c for c in ev["cells"] if c["mode"] == "autonomous"]
        if len(auto) == 1 and ev["seed"] == config["test_run_seed"]:
            row = cell(auto[0]["successes"], auto[0]["episodes"])
            row["training_seed"] = seed
            extra.append(row)

    def pooled(rows: list) -> dict:
        c = cell(sum(r["successes"] for r in rows), sum(r["episodes"] for r in rows))
        c["spread_across_agents"] = spread([r["success_rate"] for r in rows])
        return c

    replay = None
    if (work / "replay" / "operate.json").exists():
        r = json.loads((work / "replay" / "operate.json").read_text())
        replay = cell(r["successes"], r["episodes"])
        replay["ik_round_trip"] = r["ik_round_trip"]
        replay["fk_check"] = r["fk_check"]
        replay["run_seed"] = config["train_run_seed"]

    result = {
        "what": "LeRobot's diffusion policy (PyPI lerobot 0.4.4) alone against our diffusion agent alone,"
        " trained on the same demonstrations, evaluated on the same test seeds",
        "task": config["task"],
        "commit": config["commit"],
        "command": config["command"],
        "seed_set": "test",
        "test_run_seed": config["test_run_seed"],
        "episodes_per_agent": config["episodes"],
        "training_data": {
            "operator": "training",
            "episodes": config["train_episodes"],
            "run_seed": config["train_run_seed"],
            "seed_set": "training",
            "frames": json.loads((work / "export" / "meta" / "info.json").read_text())["total_frames"],
            "export": "teleop dataset export --format lerobot (observation.state: 7 joints + gripper width;"
            " observation.environment_state: the 24 scene fields; action: 7 joint deltas + width delta)",
        },
        "lerobot": {
            "version": config["lerobot_version"],
            "torch": config["torch_version"],
            "policy": "diffusion",
            "config": config["lerobot_config"],
            "command": config["lerobot_command"],
            "evaluation": "teleop run (lockstep, [operator] source = external, no agent) driven by"
            " tools/lerobot_reference/operate.py through clients/python: the policy's joint and width"
            " deltas sent as the wrist pose and grip that ask for them (FK in numpy)",
            "per_agent": lerobot,
            "pooled": pooled(lerobot),
        },
        "ours": {
            "policy": "diffusion (teleop train)",
            "command": config["agent_command"],
            "evaluation": "teleop eval --autonomous (in process, the agent's command applied directly)",
            "per_agent": ours,
            "pooled": pooled(ours),
            "other_training_seeds": extra,
        },
        "operator_alone": human,
        "mapping_check": replay,
        "wall_s": times,
    }
    out.mkdir(parents=True, exist_ok=True)
    (out / "lerobot-reference.json").write_text(json.dumps(result, indent=2) + "\n")

    lines = [
        f"# LeRobot reference row: {config['task']}",
        "",
        f"Commit `{config['commit']}`; command `{config['command']}`.",
        "",
        f"Both policies trained on the same {config['train_episodes']} human-only demonstrations"
        f" (training personas, run seed {config['train_run_seed']}, training seed set), each alone"
        f" on {config['episodes']} episodes of test run seed {config['test_run_seed']} (test seed set),"
        f" one model per training seed ({', '.join(str(s) for s in config['seeds'])}).",
        "",
        "| policy | training seed | success alone (95% Wilson CI) | train wall | eval wall |",
        "|---|---|---|---|---|",
    ]
    for name, rows in (("LeRobot diffusion (lerobot 0.4.4)", lerobot), ("ours: diffusion agent", ours)):
        for r in rows:
            tw = r.get("train_wall_s")
            lines.append(
                f"| {name} | {r['training_seed']} | {fmt(r)} | {tw if tw is not None else '-'} s |"
                f" {r['eval_wall_s']:.0f} s |"
            )
    for name, rows in (("LeRobot diffusion (lerobot 0.4.4)", lerobot), ("ours: diffusion agent", ours)):
        p = pooled(rows)
        s = p["spread_across_agents"]
        lines.append(
            f"| {name} | all {s['agents']}: mean {100 * s['mean']:.0f}%, spread"
            f" {100 * s['min']:.0f}-{100 * s['max']:.0f}% | pooled {fmt(p)} | | |"
        )
    if extra:
        lines += [
            "",
            "Our agent of other training seeds on the same data and test seeds (no LeRobot model"
            " beside them, so not pooled above): "
            + "; ".join(f"seed {r['training_seed']}: {fmt(r)}" for r in extra)
            + ".",
        ]
    if human:
        lines += [
            "",
            f"For scale, the {human['operator']} surrogate operator alone on the same seeds: {fmt(human)}.",
        ]
    lc = config["lerobot_config"]
    lines += [
        "",
        "## LeRobot's configuration",
        "",
        f"`{config['lerobot_command']}`",
        "",
        ", ".join(f"{k} {v}" for k, v in lc.items()) + ".",
        "",
        "## Checks of the evaluation harness",
        "",
    ]
    if replay:
        rt = replay["ik_round_trip"]
        lines.append(
            f"- The mapping alone: the export's recorded actions replayed open loop through the same"
            f" operator on their own run seed ({replay['run_seed']}) succeed {fmt(replay)}; the human"
            f" action ik-blend made of each input lands the TCP {1000 * rt['mean_tcp_position_error_m']:.3f} mm"
            f" (p99 {1000 * rt['p99_tcp_position_error_m']:.3f} mm) from where the recorded action takes"
            f" it, on steps of {1000 * rt['mean_tcp_step_wanted_m']:.2f} mm; joint-delta cosine"
            f" {rt['mean_cosine_joint_deltas']:.5f}."
        )
    for r in lerobot:
        rt, fk = r["ik_round_trip"], r["fk_check"]
        lines.append(
            f"- LeRobot seed {r['training_seed']}: the numpy FK against the driver's TCP, at most"
            f" {fk['max_position_error_m']:.1e} m and {fk['max_orientation_error_rad']:.1e} rad; the"
            f" policy's actions through ik-blend land the TCP {1000 * rt['mean_tcp_position_error_m']:.3f} mm"
            f" (p99 {1000 * rt['p99_tcp_position_error_m']:.3f} mm) from where they ask, on steps of"
            f" {1000 * rt['mean_tcp_step_wanted_m']:.2f} mm; {r['num_inference_steps']} denoising steps,"
            f" {r['inference_s']['mean'] * 1000:.0f} ms a tick on average."
        )
    progressed = [r for r in lerobot if r.get("progress")]
    if progressed:
        lines += ["", "## How far LeRobot's policy got", ""]
        for r in progressed:
            g = r["progress"]
            lines.append(
                f"- seed {r['training_seed']}: the TCP came within 2 cm of the cube in"
                f" {g['tcp_within_2cm_of_cube']}/{g['episodes']} episodes (median closest"
                f" {100 * g['median_closest_tcp_to_cube_m']:.1f} cm), the cube rose 2 cm or more in"
                f" {g['cube_lifted_2cm']}/{g['episodes']}."
            )
    lines += ["", "## Wall times (s)", ""]
    lines += [f"- {k}: {v}" for k, v in times.items()]
    # What the person who ran it has to say about this run (WORK/notes.md).
    notes = work / "notes.md"
    if notes.exists():
        lines += ["", "## Notes on this run", "", notes.read_text().strip()]
        result["notes"] = notes.read_text().strip()
        (out / "lerobot-reference.json").write_text(json.dumps(result, indent=2) + "\n")
    (out / "lerobot-reference.md").write_text("\n".join(lines) + "\n")
    print(f"summarize: wrote {out}/lerobot-reference.json and .md")


if __name__ == "__main__":
    main()
