"""Checks a LeRobot v3.0 export with pyarrow against the source episodes.

Usage: check_lerobot_export.py EXPORT EXPECTED.json FOREIGN_OUT

EXPECTED.json is written by the Rust test from our own episode files. The
script reads every file of the export as LeRobot would, compares schema,
lengths and values (observation.state: the robot's own state;
observation.environment_state: the task observation's scene fields, by
name), then writes two foreign datasets for the import: FOREIGN_OUT-lerobot-only
(LeRobot's columns only, as exported) and FOREIGN_OUT (the same frames as
another tool stores them with our task observation as its state, another
task string).
"""

import json
import math
import os
import shutil
import sys

import pyarrow as pa
import pyarrow.parquet as pq


def fail(what):
    print(f"check_lerobot_export: {what}", file=sys.stderr)
    sys.exit(1)


def expect(cond, what):
    if not cond:
        fail(what)


def main():
    export, expected_path, foreign = sys.argv[1:4]
    expected = json.load(open(expected_path))
    episodes = expected["episodes"]
    obs_dim, act_dim = expected["observation_dim"], expected["action_dim"]
    robot_dim = expected["robot_state_dim"]

    info = json.load(open(os.path.join(export, "meta/info.json")))
    expect(info["codebase_version"] == "v3.0", f"version {info['codebase_version']}")
    expect(info["fps"] == expected["fps"], f"fps {info['fps']}")
    expect(info["total_episodes"] == len(episodes), "total_episodes")
    total = sum(e["length"] for e in episodes)
    expect(info["total_frames"] == total, f"total_frames {info['total_frames']} != {total}")
    expect(info["total_tasks"] == 1, "total_tasks")
    expect(info["chunks_size"] == 1000 and info["data_files_size_in_mb"] == 100, "chunk settings")
    expect(info["data_path"] == "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet", "data_path")
    features = info["features"]
    expect(features["observation.state"]["shape"] == [robot_dim], "observation.state shape")
    expect(features["observation.state"]["dtype"] == "float32", "observation.state dtype")
    expect(features["observation.state"]["names"][:2] == ["joint.0", "joint.1"],
           f"observation.state names {features['observation.state']['names']}")
    expect(features["teleop.observation"]["shape"] == [obs_dim], "teleop.observation shape")
    obs_names = features["teleop.observation"]["names"]
    expect(len(obs_names) == obs_dim, "teleop.observation names")
    env = features["observation.environment_state"]
    env_names = env["names"]
    expect(env["shape"] == [len(env_names)] and env["dtype"] == "float32", f"environment {env}")
    # Gripper pick-and-place: every field but the robot's own finger gap.
    expect(len(env_names) == obs_dim - 3, f"environment names {env_names}")
    expect(all(n in obs_names for n in env_names), "environment names are observation names")
    expect(not any(n.startswith("left_from_right_finger") for n in env_names),
           "the finger gap is the robot's, not the scene's")
    env_at = [obs_names.index(n) for n in env_names]
    expect(features["action"]["shape"] == [act_dim], "action shape")
    for key in ["timestamp", "frame_index", "episode_index", "index", "task_index"]:
        expect(features[key]["shape"] == [1], f"{key} shape")
    expect(list(features)[-5:] == ["timestamp", "frame_index", "episode_index", "index", "task_index"],
           f"feature order {list(features)}")

    data = pq.read_table(os.path.join(export, "data/chunk-000/file-000.parquet"))
    schema = data.schema
    expect(schema.field("observation.state").type == pa.list_(pa.float32(), robot_dim),
           f"observation.state is {schema.field('observation.state').type}")
    expect(schema.field("teleop.observation").type == pa.list_(pa.float32(), obs_dim),
           "teleop.observation type")
    expect(schema.field("action").type == pa.list_(pa.float32(), act_dim), "action type")
    expect(schema.field("teleop.human_action").type == pa.list_(pa.float32(), act_dim), "human action type")
    expect(schema.field("teleop.stamps_ns").type == pa.list_(pa.int64(), 8), "stamps type")
    expect(schema.field("timestamp").type == pa.float32(), "timestamp type")
    expect(schema.field("teleop.agent_action").type == pa.list_(pa.float32(), act_dim), "agent action type")
    for key in ["frame_index", "episode_index", "index", "task_index", "teleop.command_source", "teleop.gaps",
                "teleop.proposal", "teleop.denoise_steps", "teleop.command_flags"]:
        expect(schema.field(key).type == pa.int64(), f"{key} type")
    expect(schema.names == list(features), f"columns {schema.names} != features")
    hf = json.loads(schema.metadata[b"huggingface"])["info"]["features"]
    expect(hf["action"] == {"_type": "Sequence", "feature": {"_type": "Value", "dtype": "float32"},
                            "length": act_dim}, f"huggingface action {hf['action']}")
    expect(data.num_rows == total, f"{data.num_rows} rows, {total} frames")

    rows = data.to_pylist()
    at = 0
    for i, ep in enumerate(episodes):
        frames = rows[at:at + ep["length"]]
        for t, row in enumerate(frames):
            where = f"episode {i} frame {t}"
            expect(row["episode_index"] == i and row["frame_index"] == t and row["index"] == at + t, where)
            expect(row["task_index"] == 0, where)
            expect(row["teleop.observation"] == ep["observations"][t], f"{where}: observation")
            expect(row["observation.state"] == ep["robot_states"][t], f"{where}: robot state")
            expect(row["observation.environment_state"] == [ep["observations"][t][j] for j in env_at],
                   f"{where}: environment state")
            expect(row["action"] == ep["commands"][t], f"{where}: action (the command)")
            expect(row["teleop.human_action"] == ep["human_actions"][t], f"{where}: human action")
            expect(row["teleop.command_source"] == ep["command_sources"][t], f"{where}: source")
            expect(row["teleop.gaps"] == ep["gaps"][t], f"{where}: gaps")
            expect(row["teleop.gamma"] == ep["gamma"], f"{where}: gamma")
            # Human-only collection: the agent proposed nothing.
            expect(row["teleop.proposal"] == 0 and row["teleop.denoise_steps"] == 0, f"{where}: proposal")
            expect(row["teleop.agent_action"] == [0.0] * act_dim, f"{where}: agent action")
            expect(row["teleop.tick"] == ep["ticks"][t], f"{where}: tick")
            expect(row["teleop.stamps_ns"] == ep["stamps"][t], f"{where}: stamps")
            want_ts = (ep["ticks"][t] - ep["ticks"][0]) / expected["fps"]
            expect(abs(row["timestamp"] - want_ts) < 1e-5, f"{where}: timestamp {row['timestamp']}")
        at += ep["length"]

    meta = pq.read_table(os.path.join(export, "meta/episodes/chunk-000/file-000.parquet")).to_pylist()
    expect(len(meta) == len(episodes), "episodes table rows")
    at = 0
    for i, (m, ep) in enumerate(zip(meta, episodes)):
        expect(m["episode_index"] == i and m["length"] == ep["length"], f"episode {i} length")
        expect(m["dataset_from_index"] == at and m["dataset_to_index"] == at + ep["length"], f"episode {i} range")
        expect(m["data/chunk_index"] == 0 and m["data/file_index"] == 0, f"episode {i} file")
        expect(m["tasks"] == [expected["instruction"]], f"episode {i} tasks {m['tasks']}")
        expect(m["teleop/seed"] == ep["seed"] and m["teleop/outcome"] == ep["outcome"], f"episode {i} meta")
        expect(m["teleop/persona"] == "demonstrator", f"episode {i} persona {m['teleop/persona']}")
        expect(m["stats/action/count"] == [ep["length"]], f"episode {i} stats count")
        first = [row[0] for row in ep["robot_states"]]
        expect(math.isclose(m["stats/observation.state/min"][0], min(first), abs_tol=1e-7), f"episode {i} min")
        at += ep["length"]

    tasks = pq.read_table(os.path.join(export, "meta/tasks.parquet"))
    expect(tasks.schema.pandas_metadata["index_columns"] == ["task"], "tasks index")
    expect(tasks.to_pylist() == [{"task_index": 0, "task": expected["instruction"]}], f"tasks {tasks.to_pylist()}")

    stats = json.load(open(os.path.join(export, "meta/stats.json")))
    all_obs = [o for ep in episodes for o in ep["observations"]]
    all_env = [[o[j] for j in env_at] for o in all_obs]
    all_robot = [r for ep in episodes for r in ep["robot_states"]]
    for key, vectors in [("teleop.observation", all_obs), ("observation.environment_state", all_env),
                         ("observation.state", all_robot)]:
        got = stats[key]
        for j in range(len(vectors[0])):
            column = [o[j] for o in vectors]
            mean = sum(column) / len(column)
            std = math.sqrt(sum((x - mean) ** 2 for x in column) / len(column))
            expect(math.isclose(got["mean"][j], mean, rel_tol=1e-9, abs_tol=1e-9), f"{key} mean {j}")
            expect(math.isclose(got["std"][j], std, rel_tol=1e-6, abs_tol=1e-9), f"{key} std {j}")
            expect(got["min"][j] == min(column) and got["max"][j] == max(column), f"{key} min/max {j}")
        expect(got["count"] == [total], f"{key} stats count")

    # LeRobot's columns only, as exported; then the same frames as another
    # tool stores them, our task observation as its state.
    lerobot = ["observation.state", "observation.environment_state", "action", "timestamp",
               "frame_index", "episode_index", "index", "task_index"]
    ep_table = pq.read_table(os.path.join(export, "meta/episodes/chunk-000/file-000.parquet"))
    keep = [n for n in ep_table.schema.names if not n.startswith("teleop/")]
    own_state = data.select(lerobot).set_column(0, "observation.state", data.column("teleop.observation"))
    own_features = {k: v for k, v in features.items() if k in lerobot}
    own_features["observation.state"] = features["teleop.observation"]
    for out, table, kept in [(f"{foreign}-lerobot-only", data.select(lerobot),
                              {k: v for k, v in features.items() if k in lerobot}),
                             (foreign, own_state, own_features)]:
        if os.path.exists(out):
            shutil.rmtree(out)
        os.makedirs(os.path.join(out, "data/chunk-000"))
        os.makedirs(os.path.join(out, "meta/episodes/chunk-000"))
        pq.write_table(table, os.path.join(out, "data/chunk-000/file-000.parquet"))
        pq.write_table(ep_table.select(keep), os.path.join(out, "meta/episodes/chunk-000/file-000.parquet"))
        pq.write_table(pa.table({"task_index": [0], "task": ["stack the blocks"]}),
                       os.path.join(out, "meta/tasks.parquet"))
        json.dump(dict(info, features=kept), open(os.path.join(out, "meta/info.json"), "w"), indent=4)
    print(f"checked {len(episodes)} episodes, {total} frames; wrote {foreign} and {foreign}-lerobot-only")


main()
