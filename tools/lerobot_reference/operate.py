"""The evaluation operator of the LeRobot reference row: plays the operator of
a `teleop run` group whose operator is external (``[operator] source =
"external"``, lockstep, no agent) with a LeRobot policy trained on our
LeRobot export, and writes each episode's outcome.

Each observation becomes the policy's input exactly as the export lays a
frame out (services/lerobot/src/features.rs): ``observation.state`` = the
measured robot, the 7 Panda joints then the gripper width
(teleop_dataset::robot_state_row); ``observation.environment_state`` = the
task observation's scene fields in catalog order (``TASKS[task]``, the
fields with ``scene`` set). The policy's action is the export's ``action``:
7 joint deltas (rad) and the gripper width delta (m) of one tick.

ik-blend maps the wrist POSITION relatively (this tick's wrist position
minus the last one moves the TCP) and the grip absolutely
(services/ik-blend/src/retarget.rs), so the action is sent as the operator
input that asks for it:

    wrist_position    = previous wrist_position + FK(q + dq).pos - FK(q).pos
    wrist_orientation = FK(q + dq).rot                         (absolute)
                      = FK(q + dq).rot FK(q).rot^T previous    (relative)
    grip              = 1 - (width + dwidth) / GRIPPER_MAX_WIDTH

The ORIENTATION is mapped absolutely by ik-blend at the commit this was
written against, and relatively where the run's effective profile says
``[ik-blend] orientation = "relative"`` (the TCP turns by the wrist's turn
since the last tick): either way the TCP target is FK(q + dq).

with the Panda's TCP forward kinematics mirrored in numpy (panda_fk.py) and
checked on every observation against the driver's measured TCP. The human
action ik-blend made of each input is compared with the policy's action
(how much the FK / IK round trip changed it).
"""

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "clients" / "python"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import teleop_client as tc  # noqa: E402
from panda_fk import GRIPPER_MAX_WIDTH, quaternion, quaternion_angle, tcp_pose  # noqa: E402

DOF = 7


def scene_indices(spec) -> list:
    """Indices of the task observation's scene fields, in catalog order: the
    export's ``observation.environment_state``."""
    return [i for f in spec.observation if f.scene for i in range(f.start, f.start + f.len)]


def load_policy(path: str, num_inference_steps):
    import torch

    from lerobot.policies.diffusion.modeling_diffusion import DiffusionPolicy
    from lerobot.policies.factory import make_pre_post_processors

    policy = DiffusionPolicy.from_pretrained(path)
    if num_inference_steps:
        policy.config.num_inference_steps = num_inference_steps
        policy.diffusion.num_inference_steps = num_inference_steps
    policy.eval()
    pre, post = make_pre_post_processors(
        policy_cfg=policy.config,
        pretrained_path=path,
        preprocessor_overrides={"device_processor": {"device": "cpu"}},
    )

    def act(state: np.ndarray, env: np.ndarray) -> np.ndarray:
        batch = {
            "observation.state": torch.from_numpy(state.astype(np.float32)),
            "observation.environment_state": torch.from_numpy(env.astype(np.float32)),
        }
        with torch.inference_mode():
            action = policy.select_action(pre(batch))
            action = post(action)
        return action.reshape(-1).numpy().astype(np.float64)

    return policy, act


def load_replay(export: str):
    """The check of the action mapping itself: the export's recorded actions,
    episode by episode, sent through the same mapping on the run seed the
    export was recorded on (open loop; the lockstep simulator is
    deterministic for a seed, so a faithful mapping replays its successes)."""
    import pyarrow.parquet as pq

    root = Path(export)
    table = pq.read_table(
        sorted((root / "data").rglob("*.parquet")),
        columns=["episode_index", "frame_index", "action"],
    ).to_pydict()
    meta = pq.read_table(
        sorted((root / "meta" / "episodes").rglob("*.parquet")), columns=["episode_index", "teleop/seed"]
    ).to_pydict()
    seeds = dict(zip(meta["episode_index"], meta["teleop/seed"]))
    actions = {}
    for e, f, a in zip(table["episode_index"], table["frame_index"], table["action"]):
        actions.setdefault(e, {})[f] = np.array(a, dtype=np.float64)
    return seeds, actions


def orientation_mapping(run_dir) -> str:
    """``[ik-blend] orientation`` of the run's effective profile
    (runs/<id>/profile.toml): "absolute" where the key does not exist."""
    import tomllib

    path = Path(run_dir) / "profile.toml"
    for _ in range(100):
        if path.exists():
            break
        time.sleep(0.1)
    profile = tomllib.loads(path.read_text()) if path.exists() else {}
    mode = profile.get("ik-blend", {}).get("orientation", "absolute")
    if mode not in ("absolute", "relative"):
        sys.exit(f"operate: {path} has [ik-blend] orientation = {mode!r}")
    return mode


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs-dir", required=True, help="the runs directory of the teleop run")
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--policy", help="a LeRobot pretrained_model directory")
    source.add_argument(
        "--replay",
        help="a LeRobot export recorded on the run's seed: replay its actions (checks the mapping)",
    )
    parser.add_argument("--episodes", type=int, required=True)
    parser.add_argument("--out", required=True, help="the JSON of the episodes")
    parser.add_argument("--num-inference-steps", type=int, default=0, help="0: the policy's own")
    args = parser.parse_args()

    import torch

    torch.set_num_threads(1)
    t0 = time.monotonic()
    if args.policy:
        policy, act = load_policy(args.policy, args.num_inference_steps)
        print(f"operate: policy loaded in {time.monotonic() - t0:.1f} s", flush=True)
    else:
        policy = None
        replay_seeds, replay = load_replay(args.replay)
        print(f"operate: replaying {len(replay)} episodes of {args.replay}", flush=True)

    episodes = {}
    fk_err_pos, fk_err_rot = 0.0, 0.0
    # Per tick, the human action ik-blend made against the policy's action:
    # (cosine of the joint deltas, TCP position error (m), TCP step the
    # policy asked for (m), TCP orientation error (rad), width delta error (m)).
    fidelity = []
    intended = {}  # tick -> (measured q, the policy's action)
    # Per episode, how far it got (gripper pick-and-place's fields): the
    # closest the TCP came to the cube (m), the highest the cube rose over
    # its first height (m), the cube's last distance to the target (m).
    progress = {}
    inference_s = []
    ticks = 0
    start = time.monotonic()
    group = tc.Group.from_runs_dir(args.runs_dir, timeout=300)
    orientation = orientation_mapping(group.run_dir)
    print(f"operate: ik-blend maps the orientation {orientation}ly", flush=True)
    with group:
        observations = group.subscribe(tc.Observation, buffer=16, timeout=60)
        events = group.subscribe(tc.EpisodeEvent, buffer=64, timeout=60)
        humans = group.subscribe(tc.HumanAction, buffer=256, timeout=60)
        operator = group.operator(timeout=60)
        current, wrist, wrist_rot, scene = None, None, None, None
        ended = 0
        idle_since = time.monotonic()
        while ended < args.episodes:
            for ev in events.drain():
                kind = tc.EpisodeEventKind(ev.kind)
                rec = episodes.setdefault(int(ev.episode), {"episode": int(ev.episode)})
                rec["seed"] = int(ev.seed)
                if kind == tc.EpisodeEventKind.STARTED:
                    continue
                if "outcome" not in rec:
                    rec["outcome"] = kind.name.lower()
                    rec["steps"] = int(ev.steps)
                    rec.update(progress.pop(int(ev.episode), {}))
                    if kind != tc.EpisodeEventKind.ABORTED:
                        ended += 1
                    done = sum(1 for e in episodes.values() if e.get("outcome") == "succeeded")
                    print(
                        f"operate: episode {ev.episode} {rec['outcome']} after {ev.steps} ticks"
                        f" ({done}/{ended} succeeded, {time.monotonic() - start:.0f} s)",
                        flush=True,
                    )
            for h in humans.drain():
                sent = intended.pop(int(h.tick), None)
                if sent is None:
                    continue
                q, a = sent
                got = np.array(h.values[: h.len], dtype=np.float64)
                dq, dh = a[:DOF], got[:DOF]
                n = np.linalg.norm(dq) * np.linalg.norm(dh)
                cos = float(dq @ dh / n) if n > 0 else float("nan")
                # Where the human action takes the TCP against where the
                # policy's action would have.
                p_want, r_want = tcp_pose(q + dq)
                p_got, r_got = tcp_pose(q + dh)
                p_now, _ = tcp_pose(q)
                step = float(np.linalg.norm(p_want - p_now))
                err = float(np.linalg.norm(p_got - p_want))
                rot = quaternion_angle(quaternion(r_want), quaternion(r_got))
                fidelity.append((cos, err, step, rot, abs(float(got[DOF] - a[DOF]))))
            if ended >= args.episodes:
                break
            batch = observations.wait(timeout=1.0)
            if not batch:
                if time.monotonic() - idle_since > 120:
                    sys.exit(f"operate: no observation for 120 s after {ended} episodes")
                continue
            idle_since = time.monotonic()
            for obs in batch:
                spec = tc.TASKS[tc.TaskId(obs.task)]
                if scene is None:
                    scene = scene_indices(spec)
                values = np.array(obs.values[: obs.len], dtype=np.float64)
                q = np.array(obs.robot.joint_positions[:DOF], dtype=np.float64)
                width = float(obs.robot.gripper_width)
                pos, rot = tcp_pose(q)
                fk_err_pos = max(fk_err_pos, float(np.abs(pos - np.array(obs.robot.tcp_position)).max()))
                fk_err_rot = max(fk_err_rot, quaternion_angle(quaternion(rot), obs.robot.tcp_orientation))
                if obs.episode != current:
                    current = obs.episode
                    if policy is not None:
                        policy.reset()
                    elif replay_seeds.get(int(obs.episode)) != int(obs.episode_seed):
                        sys.exit(
                            f"operate: episode {obs.episode} has seed {obs.episode_seed}, the"
                            f" export's {replay_seeds.get(int(obs.episode))}: not its run seed"
                        )
                    wrist, wrist_rot = pos.copy(), rot.copy()
                if spec.name == "gripper-pick-place":
                    f = {fl.name: values[fl.start : fl.start + fl.len] for fl in spec.observation}
                    z = float(f["cube_position"][2])
                    p = progress.setdefault(int(obs.episode), {"_z0": z})
                    p["closest_tcp_to_cube_m"] = min(
                        p.get("closest_tcp_to_cube_m", 1e9), float(np.linalg.norm(f["cube_from_tcp"]))
                    )
                    p["highest_cube_rise_m"] = max(p.get("highest_cube_rise_m", 0.0), z - p["_z0"])
                    p["last_cube_to_target_m"] = float(np.linalg.norm(f["target_from_cube"]))
                state = np.concatenate([q, [width]])
                env = values[scene]
                t = time.monotonic()
                if policy is not None:
                    a = act(state, env)
                else:
                    steps = replay[int(obs.episode)]
                    a = steps.get(int(obs.episode_step), np.zeros(DOF + 1))
                inference_s.append(time.monotonic() - t)
                intended[int(obs.tick)] = (q, a)
                dq, dw = a[:DOF], float(a[DOF])
                pos1, rot1 = tcp_pose(q + dq)
                wrist = wrist + (pos1 - pos)
                wrist_rot = rot1 if orientation == "absolute" else rot1 @ rot.T @ wrist_rot
                grip = min(1.0, max(0.0, 1.0 - (width + dw) / GRIPPER_MAX_WIDTH))
                operator.send(obs, wrist.tolist(), quaternion(wrist_rot).tolist(), grip=grip)
                ticks += 1
    wall = time.monotonic() - start
    for e in episodes.values():
        e.pop("_z0", None)
    eps = sorted(
        (e for e in episodes.values() if e.get("outcome") in ("succeeded", "timed_out")),
        key=lambda e: e["episode"],
    )[: args.episodes]
    successes = sum(1 for e in eps if e["outcome"] == "succeeded")
    fid = np.array(fidelity) if fidelity else np.zeros((0, 5))

    def nanmean(m, col):
        return float(np.nanmean(m[:, col])) if len(m) else None

    def percentile(m, col, pct):
        return float(np.nanpercentile(m[:, col], pct)) if len(m) else None

    inf = np.array(inference_s) if inference_s else np.zeros(0)
    out = {
        "episodes": len(eps),
        "successes": successes,
        "per_episode": eps,
        "ticks": ticks,
        "wall_s": round(wall, 1),
        "policy": os.path.abspath(args.policy) if args.policy else None,
        "orientation_mapping": orientation,
        "replay": os.path.abspath(args.replay) if args.replay else None,
        "num_inference_steps": (
            int(policy.config.num_inference_steps or policy.config.num_train_timesteps)
            if policy is not None
            else None
        ),
        "fk_check": {
            "max_position_error_m": fk_err_pos,
            "max_orientation_error_rad": fk_err_rot,
        },
        "ik_round_trip": {
            "ticks": int(fid.shape[0]),
            "mean_cosine_joint_deltas": nanmean(fid, 0),
            "mean_tcp_step_wanted_m": nanmean(fid, 2),
            "mean_tcp_position_error_m": nanmean(fid, 1),
            "p99_tcp_position_error_m": percentile(fid, 1, 99),
            "mean_tcp_orientation_error_rad": nanmean(fid, 3),
            "mean_width_delta_error_m": nanmean(fid, 4),
        },
        "inference_s": {
            "mean": float(inf.mean()) if len(inf) else None,
            "max": float(inf.max()) if len(inf) else None,
        },
    }
    Path(args.out).write_text(json.dumps(out, indent=2) + "\n")
    print(
        f"operate: {successes}/{len(eps)} succeeded in {wall:.0f} s; FK check {fk_err_pos:.2e} m,"
        f" {fk_err_rot:.2e} rad; IK round trip: TCP error {out['ik_round_trip']['mean_tcp_position_error_m']} m"
        f" of a {out['ik_round_trip']['mean_tcp_step_wanted_m']} m step, joint cosine"
        f" {out['ik_round_trip']['mean_cosine_joint_deltas']}",
        flush=True,
    )
    if fk_err_pos > 1e-4:
        sys.exit(f"operate: the numpy FK differs from the driver's TCP by {fk_err_pos} m")


if __name__ == "__main__":
    main()
