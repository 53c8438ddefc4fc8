"""The client without a group: the mirrors, finding a run's configuration,
the errors, and the ports on services this test creates itself (under
``$TELEOP_IOX_PREFIX``, or a prefix of its own; removed at the end).

    PYTHONPATH=clients/python python -m unittest discover -s clients/python/tests
"""

import ctypes
import math
import os
import shutil
import tempfile
import unittest
from pathlib import Path

import iceoryx2 as iox2

import teleop_client as tc
from teleop_client import messages

# A prefix from the environment is the caller's to check and clean up.
GIVEN_PREFIX = os.environ.get(tc.PREFIX_ENV)
PREFIX = GIVEN_PREFIX or f"tl_pyu_{os.getpid():x}_"


def tearDownModule() -> None:
    if GIVEN_PREFIX:
        return
    # What iceoryx2 keeps per prefix once the last node is gone.
    shutil.rmtree(tc.ROOT_PATH_TEMPLATE.format(prefix=PREFIX), ignore_errors=True)
    for name in os.listdir("/dev/shm"):
        if name.startswith(PREFIX):
            os.remove(os.path.join("/dev/shm", name))


class Mirrors(unittest.TestCase):
    def test_sizes_and_offsets_are_rusts(self) -> None:
        self.assertEqual(ctypes.sizeof(tc.Observation), 672)
        self.assertEqual(ctypes.alignment(tc.Observation), 8)
        self.assertEqual(tc.Observation.stamps.offset, 608)
        self.assertEqual(tc.OperatorInput.stamps.offset, 120)
        self.assertEqual(ctypes.sizeof(tc.SceneShapes), 5400)
        self.assertEqual(set(tc.RUST_LAYOUTS), set(tc.MIRRORS))
        messages.check_layouts()

    def test_a_layout_that_differs_fails_the_check(self) -> None:
        size, align, fields = tc.RUST_LAYOUTS["Tick"]
        moved = dict(fields, mode=(28, "u32"))
        with self.assertRaisesRegex(tc.LayoutMismatch, "offset of mode is 24 in ctypes, 28"):
            messages.check_layouts({"Tick": (size, align, moved)})
        # A u32 where Rust has an f32 lays out the same: the type tells.
        retyped = dict(fields, mode=(24, "f32"))
        with self.assertRaisesRegex(tc.LayoutMismatch, "type of mode is u32 in ctypes, f32"):
            messages.check_layouts({"Tick": (size, align, retyped)})

        class Short(ctypes.Structure):
            _fields_ = [("tick", ctypes.c_uint32)]

        with self.assertRaisesRegex(tc.LayoutMismatch, "regenerate"):
            messages.check_layouts({"Tick": (size, align, fields)}, {"Tick": Short})
        self.assertEqual(messages.rust_type(tc.SceneShapes._fields_[-1][1]), "[SceneShape; 96]")

    def test_enums_tables_and_services(self) -> None:
        self.assertEqual(tc.CommandSource.FALLBACK_HUMAN, 2)
        self.assertEqual(tc.CommandSource.FALLBACK_HUMAN.text(), "fallback-human")
        self.assertIs(tc.CommandSource.from_text("held"), tc.CommandSource.HELD)
        with self.assertRaises(ValueError):
            tc.CommandSource.from_text("nobody")
        self.assertEqual(tc.Stage.COMMAND_RECEIVED, 7)
        self.assertEqual(tc.TaskId.GRIPPER_PICK_PLACE.text(), "gripper-pick-place")
        task = tc.TASKS[tc.TaskId.GRIPPER_PICK_PLACE]
        self.assertEqual((task.observation_dim, task.action_dim), (27, 8))
        self.assertEqual(sum(f.len for f in task.observation), task.observation_dim)
        self.assertEqual(len(tc.SERVICES), 18)
        self.assertEqual(tc.SERVICES[tc.services.HOST_READY].publisher, "launcher")
        for name, spec in tc.SERVICES.items():
            self.assertEqual(spec.name, name)
            self.assertEqual(spec.message.type_name(), spec.type_name)
        self.assertEqual(tc.SERVICES[tc.services.CONTROL].co_publishers, ("console",))
        self.assertEqual(tc.Observation.HELD_BEFORE, 1)
        obs = tc.Observation()
        obs.values[2] = 0.5
        self.assertEqual(obs.to_dict()["values"][:3], [0.0, 0.0, 0.5])
        self.assertEqual(len(obs.to_dict()["stamps"]["ns"]), 8)


class FindingARun(unittest.TestCase):
    def setUp(self) -> None:
        self.dir = Path(tempfile.mkdtemp())

    def tearDown(self) -> None:
        shutil.rmtree(self.dir)

    def test_a_missing_or_incomplete_run_dir_says_so(self) -> None:
        with self.assertRaisesRegex(tc.RunNotFound, "no run directory"):
            tc.Group.from_run_dir(self.dir / "nope")
        with self.assertRaisesRegex(tc.ConfigNotFound, "config/iceoryx2.toml"):
            tc.Group.from_run_dir(self.dir)
        (self.dir / "config").mkdir()
        (self.dir / tc.RUN_CONFIG_FILE).write_text("[global\nprefix = ")
        with self.assertRaisesRegex(tc.ConfigInvalid, "cannot read"):
            tc.Group.from_run_dir(self.dir)

    def test_the_running_run_is_the_newest_without_a_summary(self) -> None:
        with self.assertRaises(tc.RunNotFound):
            tc.running_run(self.dir / "none")
        with self.assertRaisesRegex(tc.RunNotFound, "is running"):
            tc.running_run(self.dir)
        for i, name in enumerate(["run1", "run2", "run3"]):
            (self.dir / name / "config").mkdir(parents=True)
            config = self.dir / name / tc.RUN_CONFIG_FILE
            config.write_text("")
            os.utime(config, (1000 + i, 1000 + i))
        (self.dir / "run3" / "summary.json").write_text("{}")
        self.assertEqual(tc.running_run(self.dir), self.dir / "run2")
        with self.assertRaises(tc.RunNotFound):
            tc.Group.from_runs_dir(self.dir / "none", timeout=0.1)

    def test_a_bad_prefix_says_so(self) -> None:
        with self.assertRaisesRegex(tc.ConfigInvalid, "at most 28"):
            tc.Group.from_prefix("x" * 29)
        with self.assertRaisesRegex(tc.ConfigInvalid, "no valid iceoryx2 prefix"):
            tc.Group.from_prefix("a/b")
        config = tc.prefix_config("tl_abc_")
        self.assertEqual(config.global_cfg.root_path.to_string(), "/tmp/iceoryx2/tl_abc_/")


def create_service(node: "iox2.Node", spec: tc.ServiceSpec, message: type = None) -> tuple:
    """What a group's stage does first: the service with the graph's limits."""
    name = iox2.ServiceName.new(spec.name)
    data = (
        node.service_builder(name)
        .publish_subscribe(message or spec.message)
        .max_publishers(tc.MAX_PUBLISHERS)
        .max_subscribers(tc.MAX_SUBSCRIBERS)
        .subscriber_max_buffer_size(tc.MAX_BUFFER)
        .history_size(spec.history_size)
        .create()
    )
    event_name = iox2.ServiceName.new(spec.name + tc.services.EVENT_SUFFIX)
    event = node.service_builder(event_name).event().create()
    return data, event


class Ports(unittest.TestCase):
    def setUp(self) -> None:
        self.group = tc.Group.from_prefix(PREFIX)
        self.node = iox2.NodeBuilder.new().config(tc.prefix_config(PREFIX)).create(
            iox2.ServiceType.Ipc
        )

    def tearDown(self) -> None:
        self.group.close()
        self.node = None

    def test_unknown_and_absent_services_say_so(self) -> None:
        with self.assertRaisesRegex(tc.UnknownService, "teleop/nope.*known: "):
            self.group.subscribe("teleop/nope")
        with self.assertRaises(tc.UnknownService):
            self.group.publisher(int)
        with self.assertRaisesRegex(tc.ServiceNotAvailable, "is a group running"):
            self.group.subscribe(tc.services.RECORDER_STATUS, timeout=0.05)

    def test_messages_go_round_and_wake_the_subscriber(self) -> None:
        _keep = create_service(self.node, tc.SERVICES[tc.services.TICK])
        subscriber = self.group.subscribe(tc.Tick, buffer=8)
        publisher = self.group.publisher(tc.services.TICK)
        self.assertEqual(subscriber.wait(0.01), [])
        tick = tc.Tick(tick=41, period_ns=50_000_000, mode=tc.ClockMode.LOCKSTEP)
        tick.stamps.ns[tc.Stage.TICK] = 7
        publisher.send(tick)
        got = subscriber.wait(1.0)
        self.assertEqual(len(got), 1)
        self.assertEqual((got[0].tick, got[0].mode, got[0].stamps.ns[0]), (41, 1, 7))
        with self.assertRaisesRegex(TypeError, "carries Tick, not Command"):
            publisher.send(tc.Command())
        self.group.publisher(tc.Tick)
        with self.assertRaisesRegex(tc.PortUnavailable, "refused a publisher"):
            self.group.publisher(tc.Tick)
        with self.assertRaisesRegex(ValueError, "buffer 0"):
            self.group.subscribe(tc.Tick, buffer=0)
        with self.assertRaisesRegex(ValueError, "history 3"):
            self.group.subscribe(tc.Tick, history=3)
        subscriber.close()
        with self.assertRaisesRegex(tc.TeleopClientError, "closed"):
            subscriber.receive()

    def test_a_mirror_the_group_does_not_share_is_refused(self) -> None:
        class Other(ctypes.Structure):
            _fields_ = [("tick", ctypes.c_uint64)]

            @staticmethod
            def type_name() -> str:
                return "teleop.Command.v1"

        _keep = create_service(self.node, tc.SERVICES[tc.services.COMMAND], Other)
        with self.assertRaisesRegex(tc.ServiceNotAvailable, "IncompatibleTypes.*mirrors"):
            self.group.subscribe(tc.services.COMMAND)

    def test_the_operator_answers_an_observation_and_checks_its_values(self) -> None:
        _keep = create_service(self.node, tc.SERVICES[tc.services.OPERATOR_INPUT])
        inputs = self.group.subscribe(tc.OperatorInput)
        operator = self.group.operator()
        obs = tc.Observation(tick=12, episode=3)
        obs.stamps.ns[tc.Stage.TICK] = 100
        sent = operator.send(obs, (0.4, 0.0, 0.3), grip=0.5)
        (got,) = inputs.wait(1.0)
        self.assertEqual((got.tick, got.episode, got.valid), (12, 3, 1))
        self.assertEqual(list(got.wrist_position), [0.4000000059604645, 0.0, 0.30000001192092896])
        self.assertEqual(got.source, tc.OperatorSource.DEVICE)
        self.assertEqual(got.stamps.ns[tc.Stage.TICK], 100)
        self.assertGreater(got.stamps.ns[tc.Stage.OPERATOR_INPUT], 0)
        self.assertEqual(bytes(got), bytes(sent))
        with self.assertRaisesRegex(ValueError, "wrist_position has 2 values"):
            operator.send(obs, (0.4, 0.0))
        with self.assertRaisesRegex(ValueError, "not finite"):
            operator.send(obs, (0.4, math.nan, 0.3))
        with self.assertRaisesRegex(ValueError, "grip 2"):
            operator.send(obs, (0.4, 0.0, 0.3), grip=2.0)


if __name__ == "__main__":
    unittest.main()
