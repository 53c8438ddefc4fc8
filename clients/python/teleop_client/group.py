"""A connection to a running group: one iceoryx2 node under the run's
configuration, and typed ports on any of its services."""

import time
from pathlib import Path
from typing import Any, List, Optional, Union

import iceoryx2 as iox2

from . import run
from .errors import RunNotFound, TeleopClientError, UnknownService
from .messages import SERVICES, ServiceSpec, services
from .operator import DEVICE_ID, Device, Operator
from .ports import Publisher, Subscriber

Service = Union[str, ServiceSpec, type]
"""A service by its name (``services.OBSERVATION``), its spec, or the mirror
class of its message (``Observation``)."""


def service_spec(service: Service) -> ServiceSpec:
    """The spec of ``service``; ``UnknownService`` when the graph has none."""
    if isinstance(service, ServiceSpec):
        return service
    if isinstance(service, str):
        spec = SERVICES.get(service)
    else:
        spec = next((s for s in SERVICES.values() if s.message is service), None)
    if spec is None:
        known = ", ".join(sorted(SERVICES))
        raise UnknownService(f"{service!r} is no service of the group (known: {known})")
    return spec


class Group:
    """A running group, seen from Python.

    Use it as a context manager (or call ``close()``): the node and its ports
    are released when it ends, so the group's launcher finds nothing left."""

    def __init__(
        self,
        config: "iox2.config.Config",
        name: str = "python-client",
        run_dir: Optional[Path] = None,
    ) -> None:
        self.config = config
        self.prefix = run.prefix_of(config)
        self.run_dir = run_dir
        self._ports: List[Any] = []
        try:
            self._node = (
                iox2.NodeBuilder.new()
                .name(iox2.NodeName.new(name))
                .config(config)
                # Ctrl-C stays Python's KeyboardInterrupt.
                .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
                .create(iox2.ServiceType.Ipc)
            )
        except (iox2.NodeCreationFailure, iox2.SemanticStringError) as e:
            raise TeleopClientError(f"cannot create node {name!r}: {e!r}") from e

    @classmethod
    def from_run_dir(cls, run_dir: run.PathLike, **kwargs: Any) -> "Group":
        """The group of the run in ``run_dir`` (``runs/<run id>``)."""
        return cls(run.load_config(run_dir), run_dir=Path(run_dir), **kwargs)

    @classmethod
    def from_runs_dir(
        cls, runs_dir: run.PathLike = "runs", timeout: float = 0.0, **kwargs: Any
    ) -> "Group":
        """The group of the newest run under ``runs_dir`` that has not ended,
        waiting up to ``timeout`` seconds for one to start."""
        deadline = time.monotonic() + timeout
        while True:
            try:
                return cls.from_run_dir(run.running_run(runs_dir), **kwargs)
            except RunNotFound:
                if time.monotonic() >= deadline:
                    raise
                time.sleep(0.05)

    @classmethod
    def from_prefix(cls, prefix: Optional[str] = None, **kwargs: Any) -> "Group":
        """The group of the run with iceoryx2 prefix ``prefix`` (default:
        ``$TELEOP_IOX_PREFIX``), as ``teleop set-gamma --prefix`` finds it."""
        return cls(run.prefix_config(prefix), **kwargs)

    def _add(self, port: Any) -> Any:
        self._ports.append(port)
        return port

    def subscribe(
        self, service: Service, buffer: int = 64, history: int = 0, timeout: float = 0.0
    ) -> Subscriber:
        """A subscriber to ``service`` buffering ``buffer`` messages, taking
        ``history`` of those its publishers kept; waits up to ``timeout``
        seconds for the group to create the service."""
        return self._add(Subscriber(self._node, service_spec(service), buffer, history, timeout))

    def publisher(self, service: Service, timeout: float = 0.0) -> Publisher:
        """A publisher on ``service`` (each has two publishers at most)."""
        return self._add(Publisher(self._node, service_spec(service), timeout))

    def operator(self, timeout: float = 0.0) -> Operator:
        """A Python operator publishing ``OperatorInput``: for a group that
        runs no operator process (see ``teleop_client.operator``)."""
        return Operator(self.publisher(services.OPERATOR_INPUT, timeout))

    def device(self, device: int = DEVICE_ID, timeout: float = 0.0) -> Device:
        """A device sending ``DeviceSample`` reports to the device bridge of a
        group run with ``[operator] source = "device"``."""
        return Device(self.publisher(services.DEVICE_INPUT, timeout), device)

    def close(self) -> None:
        """Releases every port and the node."""
        for port in reversed(self._ports):
            port.close()
        self._ports.clear()
        # Dropping the last reference removes the node.
        self._node = None

    def __enter__(self) -> "Group":
        return self

    def __exit__(self, *_: Any) -> None:
        self.close()
