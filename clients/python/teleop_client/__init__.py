"""Python client of the teleop process group.

Reads any service of a running group and publishes operator input, over the
group's own iceoryx2 shared memory (PyPI ``iceoryx2`` 0.10, the version the
group links). The message classes are ctypes mirrors generated from
shared-types (``messages.py``: ``cargo run -p teleop-py-mirrors``)::

    from teleop_client import Group, services

    with Group.from_runs_dir("runs", timeout=10) as group:
        observations = group.subscribe(services.OBSERVATION, timeout=10)
        for obs in observations.wait(timeout=1.0):
            print(obs.tick, list(obs.values[: obs.len]))
"""

from .errors import (
    ConfigInvalid,
    ConfigNotFound,
    PortUnavailable,
    RunNotFound,
    ServiceNotAvailable,
    TeleopClientError,
    UnknownService,
)
from .group import Group, service_spec
from .messages import *  # noqa: F401,F403 (the mirrors are the package's vocabulary)
from .operator import Device, Operator
from .ports import Publisher, Subscriber
from .run import config_path, load_config, prefix_config, running_run

