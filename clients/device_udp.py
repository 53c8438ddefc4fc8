#!/usr/bin/env python3
"""Sends a tracked hand to the operator's device bridge over UDP: what an
external tracker script (MediaPipe, Leap Motion) would send. Standard
library only.

The group must run with `[operator] source = "device"`; the bridge listens
on `operator.device-udp` (127.0.0.1:8641 by default). Each datagram is one
JSON object (services/operator/src/device/wire.rs has the schema):

    {"type": "device", "device": "external", "clutch": true,
     "position": [x, y, z], "orientation": [qx, qy, qz, qw], "grip": 0..1,
     "fingertips": [15 values: first, middle, ring, little finger, thumb]}

in the tracker's frame turned to the robot's (x ahead, y left, z up,
metres). While "clutch" is true the robot follows the hand's motion from
where the robot was when the clutch engaged.

    python3 clients/device_udp.py [--address 127.0.0.1:8641] [--seconds 5]

This example moves the hand 4 cm to the left and back, slowly closing it.
"""

import argparse
import json
import math
import socket
import time

# The fingertips of an open hand, relative to the wrist (m).
OPEN_HAND = [
    (0.09, 0.03, 0.0),   # first
    (0.10, 0.01, 0.0),   # middle
    (0.095, -0.01, 0.0),  # ring
    (0.085, -0.03, 0.0),  # little
    (0.05, 0.05, -0.02),  # thumb
]


def sample(t, period):
    """The hand at time t of a back-and-forth of `period` seconds."""
    phase = 0.5 - 0.5 * math.cos(2 * math.pi * t / period)
    wrist = [0.3, 0.04 * phase, 1.1]
    grip = phase
    tips = []
    for x, y, z in OPEN_HAND:
        # Closing pulls the tips toward the palm.
        tips += [wrist[0] + x * (1 - 0.5 * grip), wrist[1] + y, wrist[2] + z - 0.03 * grip]
    return {
        "type": "device",
        "device": "external",
        "clutch": True,
        "position": wrist,
        "orientation": [0.0, 0.0, 0.0, 1.0],
        "grip": grip,
        "fingertips": tips,
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--address", default="127.0.0.1:8641")
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--rate", type=float, default=30.0, help="datagrams per second")
    args = parser.parse_args()
    host, port = args.address.rsplit(":", 1)
    target = (host, int(port))
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    start = time.monotonic()
    sent = 0
    while (now := time.monotonic() - start) < args.seconds:
        sock.sendto(json.dumps(sample(now, args.seconds)).encode(), target)
        sent += 1
        time.sleep(1.0 / args.rate)
    print(f"sent {sent} samples to {args.address}")


if __name__ == "__main__":
    main()
