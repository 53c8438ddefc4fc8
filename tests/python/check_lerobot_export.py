"""Checks a LeRobot v3.0 export with pyarrow against the source episodes.

Usage: check_lerobot_export.py EXPORT EXPECTED.json FOREIGN_OUT

EXPECTED.json is written by the Rust test from our own episode files. The
script reads every file of the export as LeRobot would, compares schema,
lengths and values, then writes FOREIGN_OUT: the same frames as another
tool would store them (LeRobot's columns only, another task string), for
the import of a foreign dataset.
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
    expect(features["observation.state"]["shape"] == [obs_dim], "observation.state shape")
    expect(features["observation.state"]["dtype"] == "float32", "observation.state dtype")
    expect(len(features["observation.state"]["names"]) == obs_dim, "observation.state names")
    expect(features["action"]["shape"] == [act_dim], "action shape")
    for key in ["timestamp", "frame_index", "episode_index", "index", "task_index"]:
        expect(features[key]["shape"] == [1], f"{key} shape")
    expect(list(features)[-5:] == ["timestamp", "frame_index", "episode_index", "index", "task_index"],
           f"feature order {list(features)}")

    data = pq.read_table(os.path.join(export, "data/chunk-000/file-000.parquet"))
    schema = data.schema
    expect(schema.field("observation.state").type == pa.list_(pa.float32(), obs_dim),
           f"observation.state is {schema.field('observation.state').type}")
    expect(schema.field("action").type == pa.list_(pa.float32(), act_dim), "action type")
    expect(schema.field("teleop.human_action").type == pa.list_(pa.float32(), act_dim), "human action type")
    expect(schema.field("teleop.stamps_ns").type == pa.list_(pa.int64(), 8), "stamps type")
    expect(schema.field("timestamp").type == pa.float32(), "timestamp type")
    for key in ["frame_index", "episode_index", "index", "task_index", "teleop.command_source", "teleop.gaps"]:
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
            expect(row["observation.state"] == ep["observations"][t], f"{where}: observation")
            expect(row["action"] == ep["commands"][t], f"{where}: action (the command)")
            expect(row["teleop.human_action"] == ep["human_actions"][t], f"{where}: human action")
            expect(row["teleop.command_source"] == ep["command_sources"][t], f"{where}: source")
            expect(row["teleop.gaps"] == ep["gaps"][t], f"{where}: gaps")
            expect(row["teleop.gamma"] == ep["gamma"], f"{where}: gamma")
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
        expect(m["stats/action/count"] == [ep["length"]], f"episode {i} stats count")
        first = [row[0] for row in ep["observations"]]
        expect(math.isclose(m["stats/observation.state/min"][0], min(first), abs_tol=1e-7), f"episode {i} min")
        at += ep["length"]

    tasks = pq.read_table(os.path.join(export, "meta/tasks.parquet"))
    expect(tasks.schema.pandas_metadata["index_columns"] == ["task"], "tasks index")
    expect(tasks.to_pylist() == [{"task_index": 0, "task": expected["instruction"]}], f"tasks {tasks.to_pylist()}")

    stats = json.load(open(os.path.join(export, "meta/stats.json")))
    all_obs = [o for ep in episodes for o in ep["observations"]]
    for j in range(obs_dim):
        column = [o[j] for o in all_obs]
        mean = sum(column) / len(column)
        std = math.sqrt(sum((x - mean) ** 2 for x in column) / len(column))
        got = stats["observation.state"]
        expect(math.isclose(got["mean"][j], mean, rel_tol=1e-9, abs_tol=1e-9), f"mean {j}")
        expect(math.isclose(got["std"][j], std, rel_tol=1e-6, abs_tol=1e-9), f"std {j}")
        expect(got["min"][j] == min(column) and got["max"][j] == max(column), f"min/max {j}")
    expect(stats["observation.state"]["count"] == [total], "stats count")

    # The same frames as a foreign tool stores them: LeRobot's columns only.
    if os.path.exists(foreign):
        shutil.rmtree(foreign)
    lerobot = ["observation.state", "action", "timestamp", "frame_index", "episode_index", "index", "task_index"]
    os.makedirs(os.path.join(foreign, "data/chunk-000"))
    os.makedirs(os.path.join(foreign, "meta/episodes/chunk-000"))
    pq.write_table(data.select(lerobot), os.path.join(foreign, "data/chunk-000/file-000.parquet"))
    ep_table = pq.read_table(os.path.join(export, "meta/episodes/chunk-000/file-000.parquet"))
    keep = [n for n in ep_table.schema.names if not n.startswith("teleop/")]
    pq.write_table(ep_table.select(keep), os.path.join(foreign, "meta/episodes/chunk-000/file-000.parquet"))
    pq.write_table(pa.table({"task_index": [0], "task": ["stack the blocks"]}),
                   os.path.join(foreign, "meta/tasks.parquet"))
    info["features"] = {k: v for k, v in features.items() if k in lerobot}
    json.dump(info, open(os.path.join(foreign, "meta/info.json"), "w"), indent=4)
    print(f"checked {len(episodes)} episodes, {total} frames; wrote {foreign}")


main()
