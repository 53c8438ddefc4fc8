"""Integration script (tests/tests/python_client.rs): finds the running run
under a runs directory, reads its ticks and observations and checks them,
and drives the robot through the device bridge (the group runs with
``[operator] source = "device"``): from the start of an episode it moves
the device ``--move-y`` metres to the left and checks the TCP followed.
Writes what it saw as JSON for the test to compare with the recording.
Exits 1 with the reason when a check fails.
"""

import argparse
import json
import math
import sys

import teleop_client as tc

RAMP = 30
"""Ticks over which the device moves (then it holds)."""


def check(ok: bool, what: str) -> None:
    if not ok:
        sys.exit(f"check failed: {what}")


def check_observation(obs: tc.Observation, previous: tc.Observation) -> None:
    task = tc.TASKS[tc.TaskId(obs.task)]
    check(obs.task == tc.TaskId.GRIPPER_PICK_PLACE, f"task {obs.task}")
    check(obs.driver == tc.DriverKind.SIM, f"driver {obs.driver}")
    check(obs.len == task.observation_dim, f"len {obs.len} of {task.name}")
    values = list(obs.values[: obs.len])
    check(all(math.isfinite(v) for v in values), f"values {values}")
    check(0 < obs.robot.joint_count <= tc.JOINT_CAPACITY, f"joints {obs.robot.joint_count}")
    norm = math.sqrt(sum(q * q for q in obs.robot.tcp_orientation))
    check(abs(norm - 1.0) < 1e-3, f"TCP quaternion norm {norm}")
    stamps = obs.stamps.ns
    check(0 < stamps[tc.Stage.TICK] <= stamps[tc.Stage.OBSERVATION], f"stamps {list(stamps)}")
    if previous is not None:
        check(obs.tick == previous.tick + 1, f"tick {obs.tick} after {previous.tick}")
        if obs.episode == previous.episode:
            check(obs.episode_step == previous.episode_step + 1, f"step at tick {obs.tick}")
        else:
            check(obs.episode_step == 0, f"episode {obs.episode} starts at step 0")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs-dir", required=True)
    parser.add_argument("--prefix", required=True, help="the prefix the run must have")
    parser.add_argument("--out", required=True)
    parser.add_argument("--drive-ticks", type=int, default=60)
    parser.add_argument("--move-y", type=float, default=0.03)
    parser.add_argument("--rate-hz", type=float, required=True)
    args = parser.parse_args()

    with tc.Group.from_runs_dir(args.runs_dir, timeout=20) as group:
        check(group.prefix == args.prefix, f"prefix {group.prefix} of {group.run_dir}")
        # The prefix alone gives the same configuration as the run's file.
        built = tc.prefix_config(args.prefix).global_cfg
        loaded = group.config.global_cfg
        check(built.root_path.to_string() == loaded.root_path.to_string(), "root path")
        ticks = group.subscribe(tc.services.TICK, timeout=20)
        observations = group.subscribe(tc.Observation, buffer=256, timeout=20)
        device = group.device(timeout=20)
        seen, start, driven, previous = [], None, 0, None
        while driven < args.drive_ticks:
            batch = observations.wait(timeout=5.0)
            check(bool(batch), "observations keep coming")
            for obs in batch:
                check_observation(obs, previous)
                previous = obs
                seen.append(
                    {
                        "tick": obs.tick,
                        "episode": obs.episode,
                        "values": list(obs.values[: obs.len]),
                    }
                )
                # Drive from an episode's first step, so the whole motion is in it.
                if start is None and obs.episode_step == 0:
                    start = obs
                if start is None or obs.episode != start.episode or driven >= args.drive_ticks:
                    continue
                k = min(obs.episode_step / RAMP, 1.0)
                device.send_pose((0.0, args.move_y * k, 0.0), grip=0.0)
                driven += 1
        for tick in ticks.drain():
            check(tick.mode == tc.ClockMode.FIXED_RATE, f"clock mode {tick.mode}")
            check(tick.period_ns == round(1e9 / args.rate_hz), f"period {tick.period_ns}")
        moved = [previous.robot.tcp_position[i] - start.robot.tcp_position[i] for i in range(3)]
        check(previous.episode == start.episode, "the drive stayed in one episode")
        check(0.6 * args.move_y < moved[1] < 1.4 * args.move_y, f"TCP moved {moved}")
        check(abs(moved[0]) < 0.01 and abs(moved[2]) < 0.01, f"TCP moved {moved}")
    with open(args.out, "w") as f:
        json.dump({"observations": seen, "moved": moved, "episode": start.episode}, f)
    print(f"{len(seen)} observations, drove episode {start.episode}: TCP moved {moved}")


if __name__ == "__main__":
    main()
