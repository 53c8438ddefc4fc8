"""A Python operator, for tracker scripts: the two ways a person's hand
reaches the robot.

- ``Operator`` publishes ``OperatorInput`` itself, one per observation, as
  the surrogate operator does: it takes the operator's place, so it is for a
  group that runs no operator process of its own (two operators would
  answer every tick). ik-blend maps the wrist's motion from tick to tick,
  its displacement and its turn, onto the robot's TCP (clutched), and the
  grip absolutely (``[ik-blend] orientation = "absolute"`` turns the TCP to
  the wrist's orientation instead).
- ``Device`` sends ``DeviceSample`` reports to the device bridge of a group
  run with ``[operator] source = "device"``, as the console does: the bridge
  checks every sample (range, speed, staleness) and turns the latest into
  the operator input of each tick.
"""

import math
import time
from typing import Optional, Sequence

from .messages import (
    FINGERTIP_VALUES,
    DeviceKind,
    DeviceMode,
    DeviceSample,
    Observation,
    OperatorInput,
    OperatorSource,
    Stage,
)
from .ports import Publisher

IDENTITY = (0.0, 0.0, 0.0, 1.0)
"""The unit quaternion (x, y, z, w) of no rotation."""

DEVICE_ID = 0x4000_0001
"""The default id of a ``Device``: apart from the console's (from 1) and the
UDP trackers' (from 2^31)."""


def _vector(name: str, values: Sequence[float], n: int) -> Sequence[float]:
    if len(values) != n:
        raise ValueError(f"{name} has {len(values)} values, not {n}")
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"{name} is not finite: {list(values)}")
    return values


class Operator:
    """Answers observations with ``OperatorInput`` (see the module's docs)."""

    def __init__(self, publisher: Publisher) -> None:
        self.publisher = publisher

    def send(
        self,
        observation: Observation,
        wrist_position: Sequence[float],
        wrist_orientation: Sequence[float] = IDENTITY,
        grip: float = 0.0,
        fingertips: Optional[Sequence[float]] = None,
        phase: int = 0,
        valid: bool = True,
        source: OperatorSource = OperatorSource.DEVICE,
    ) -> OperatorInput:
        """Publishes the input for ``observation``'s tick (its tick, episode
        and stamps, the operator-input stamp added) and returns it."""
        message = OperatorInput()
        message.tick = observation.tick
        message.episode = observation.episode
        message.wrist_position[:] = _vector("wrist_position", wrist_position, 3)
        message.wrist_orientation[:] = _vector("wrist_orientation", wrist_orientation, 4)
        if not (math.isfinite(grip) and 0.0 <= grip <= 1.0):
            raise ValueError(f"grip {grip} is outside [0, 1]")
        message.grip = grip
        if fingertips is not None:
            message.fingertips[:] = _vector("fingertips", fingertips, FINGERTIP_VALUES)
        message.source = int(source)
        message.valid = 1 if valid else 0
        message.phase = phase
        message.stamps = observation.stamps
        # CLOCK_MONOTONIC, as every stage stamps.
        message.stamps.ns[Stage.OPERATOR_INPUT] = time.monotonic_ns()
        self.publisher.send(message)
        return message


class Device:
    """Sends pose reports to the device bridge (see the module's docs)."""

    def __init__(self, publisher: Publisher, device: int = DEVICE_ID) -> None:
        self.publisher = publisher
        self.device = device
        self.sequence = 0

    def send_pose(
        self,
        position: Sequence[float],
        orientation: Sequence[float] = IDENTITY,
        grip: float = 0.0,
        clutch: bool = True,
        fingertips: Optional[Sequence[float]] = None,
        kind: DeviceKind = DeviceKind.EXTERNAL,
    ) -> DeviceSample:
        """Reports the device's pose (in its frame: m, quaternion x, y, z, w);
        while ``clutch`` holds, the robot follows its motion from where the
        clutch engaged. Returns the sample sent."""
        self.sequence += 1
        sample = DeviceSample()
        sample.sequence = self.sequence
        sample.received_ns = time.monotonic_ns()
        sample.device = self.device
        sample.kind = int(kind)
        sample.mode = int(DeviceMode.POSE)
        sample.clutch = 1 if clutch else 0
        sample.position[:] = _vector("position", position, 3)
        sample.orientation[:] = _vector("orientation", orientation, 4)
        if not (math.isfinite(grip) and 0.0 <= grip <= 1.0):
            raise ValueError(f"grip {grip} is outside [0, 1]")
        sample.grip = grip
        if fingertips is not None:
            sample.fingertips[:] = _vector("fingertips", fingertips, FINGERTIP_VALUES)
            sample.has_fingertips = 1
        self.publisher.send(sample)
        return sample
