"""Integration script (tests/tests/python_client.rs): plays the operator of a
group whose operator is external (``[operator] source = "external"``). Answers each observation with an ``OperatorInput``
that moves the wrist ``--move-y`` metres to the left over the first ticks,
holding the TCP's first orientation, then checks that the robot followed
and that ik-blend made a human command of every input. Exits 1 with the
reason when a check fails.
"""

import argparse
import sys

import teleop_client as tc

RAMP = 40
"""Ticks over which the wrist moves (then it holds)."""


def check(ok: bool, what: str) -> None:
    if not ok:
        sys.exit(f"check failed: {what}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    where = parser.add_mutually_exclusive_group(required=True)
    where.add_argument("--run-dir", help="the run's directory")
    where.add_argument("--runs-dir", help="the runs directory (its newest run not ended)")
    parser.add_argument("--ticks", type=int, default=60)
    parser.add_argument("--move-y", type=float, default=0.04)
    args = parser.parse_args()

    group = (
        tc.Group.from_run_dir(args.run_dir)
        if args.run_dir
        else tc.Group.from_runs_dir(args.runs_dir, timeout=20)
    )
    with group:
        # Subscribed before the first tick: the clock waits for an operator.
        observations = group.subscribe(tc.Observation, timeout=20)
        commands = group.subscribe(tc.Command, buffer=256, timeout=20)
        human_actions = group.subscribe(tc.HumanAction, buffer=256, timeout=20)
        operator = group.operator(timeout=20)
        first, last, answered = None, None, []
        while len(answered) < args.ticks:
            batch = observations.wait(timeout=10.0)
            check(bool(batch), f"an observation after {len(answered)} inputs")
            for obs in batch[: args.ticks - len(answered)]:
                if first is None:
                    first = obs
                last = obs
                k = min(len(answered) / RAMP, 1.0)
                wrist = list(first.robot.tcp_position)
                wrist[1] += args.move_y * k
                operator.send(obs, wrist, first.robot.tcp_orientation, grip=0.0)
                answered.append(obs.tick)
        # The command of the last input may still be on its way.
        made = {c.tick: c for c in commands.wait(timeout=1.0) + commands.wait(timeout=0.2)}
        humans = {h.tick for h in human_actions.drain()}
    moved = [last.robot.tcp_position[i] - first.robot.tcp_position[i] for i in range(3)]
    check(last.episode == first.episode, "one episode")
    check(0.6 * args.move_y < moved[1] < 1.4 * args.move_y, f"TCP moved {moved}")
    check(abs(moved[0]) < 0.01 and abs(moved[2]) < 0.01, f"TCP moved {moved}")
    missing = [t for t in answered if t not in made]
    check(not missing, f"no command for the inputs of ticks {missing}")
    sources = {tc.CommandSource(made[t].source) for t in answered}
    check(sources == {tc.CommandSource.HUMAN}, f"command sources {sources}")
    check(set(answered) <= humans, f"human actions missing for {set(answered) - humans}")
    print(f"answered ticks {answered[0]}..{answered[-1]}: TCP moved {moved}")


if __name__ == "__main__":
    main()
