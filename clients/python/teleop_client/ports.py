"""Typed ports on the group's services: a subscriber that hands out copies
of the messages, and a publisher that notifies the service's listeners
after each send, as the Rust stages do (``teleop_runtime::ipc``)."""

import ctypes
import time
from typing import Any, List, Optional

import iceoryx2 as iox2

from .errors import PortUnavailable, ServiceNotAvailable, TeleopClientError
from .messages import ServiceSpec, services

POLL_S = 0.002
"""How often ``Subscriber.wait`` looks for samples of a service that does
not notify (``ServiceSpec.notifies`` false)."""

# Open errors that end when the group has created the service.
_NOT_YET = ("DoesNotExist", "HangsInCreation", "IsMarkedForDestruction")
_HINTS = {
    **{reason: "; is a group running under this configuration?" for reason in _NOT_YET},
    "IncompatibleTypes": "; are the mirrors those of the running group's shared-types?",
}


def _open(what: str, spec: ServiceSpec, timeout: float, opener: Any, errors: Any) -> Any:
    """``opener()``, retried until ``timeout`` while the service does not exist."""
    deadline = time.monotonic() + timeout
    while True:
        try:
            return opener()
        except errors as e:
            reason = str(e)
            if reason in _NOT_YET and time.monotonic() < deadline:
                time.sleep(0.01)
                continue
            hint = _HINTS.get(reason, "")
            raise ServiceNotAvailable(f"cannot open {what} {spec.name}: {reason}{hint}") from e


def open_data(node: "iox2.Node", spec: ServiceSpec, timeout: float) -> Any:
    """The publish-subscribe service of ``spec`` (opened, never created: the
    group creates its services with its own limits)."""
    name = iox2.ServiceName.new(spec.name)
    return _open(
        "service",
        spec,
        timeout,
        lambda: node.service_builder(name).publish_subscribe(spec.message).open(),
        iox2.PublishSubscribeOpenError,
    )


def open_event(node: "iox2.Node", spec: ServiceSpec, timeout: float) -> Any:
    """The event service that accompanies ``spec``."""
    name = iox2.ServiceName.new(spec.name + services.EVENT_SUFFIX)
    return _open(
        "event service of",
        spec,
        timeout,
        lambda: node.service_builder(name).event().open(),
        iox2.EventOpenError,
    )


def _create(what: str, spec: ServiceSpec, builder: Any) -> Any:
    try:
        return builder.create()
    except (
        iox2.SubscriberCreateError,
        iox2.PublisherCreateError,
        iox2.ListenerCreateError,
        iox2.NotifierCreateError,
    ) as e:
        raise PortUnavailable(f"{spec.name} refused a {what}: {e}") from e


class Subscriber:
    """Receives the messages of one service as copies of its mirror class
    (the shared-memory sample is released at once)."""

    def __init__(
        self, node: "iox2.Node", spec: ServiceSpec, buffer: int, history: int, timeout: float
    ) -> None:
        self.spec = spec
        self.message = spec.message
        service = open_data(node, spec, timeout)
        limit = service.static_config.subscriber_max_buffer_size
        if not 1 <= buffer <= limit:
            raise ValueError(f"buffer {buffer} is outside 1..={limit} for {spec.name}")
        most = min(buffer, service.static_config.history_size)
        if not 0 <= history <= most:
            raise ValueError(
                f"history {history} is outside 0..={most} for {spec.name} with buffer {buffer}"
            )
        self._port = _create(
            "subscriber",
            spec,
            service.subscriber_builder().buffer_size(buffer).history_request(history),
        )
        self._listener = None
        if spec.notifies:
            event = open_event(node, spec, timeout)
            self._listener = _create("listener", spec, event.listener_builder())

    def receive(self) -> Optional[Any]:
        """The next buffered message, or None."""
        if self._port is None:
            raise TeleopClientError(f"the subscriber to {self.spec.name} is closed")
        sample = self._port.receive()
        if sample is None:
            return None
        try:
            size = ctypes.sizeof(self.message)
            return self.message.from_buffer_copy(ctypes.string_at(sample.payload_ptr, size))
        finally:
            sample.delete()

    def drain(self) -> List[Any]:
        """Every buffered message, oldest first."""
        out = []
        while (message := self.receive()) is not None:
            out.append(message)
        return out

    def wait(self, timeout: float) -> List[Any]:
        """The buffered messages, blocking up to ``timeout`` seconds for the
        next one when there are none (empty when none came)."""
        deadline = time.monotonic() + timeout
        while True:
            out = self.drain()
            left = deadline - time.monotonic()
            if out or left <= 0:
                return out
            if self._listener is not None:
                # Woken by the publisher's notification after its send.
                self._listener.timed_wait(iox2.Duration.from_secs_f64(left))
            else:
                time.sleep(min(POLL_S, left))

    def close(self) -> None:
        """Releases the ports (also done when the group closes)."""
        for port in (self._listener, self._port):
            if port is not None:
                port.delete()
        self._listener = self._port = None


class Publisher:
    """Sends messages of one service and wakes its subscribers."""

    def __init__(self, node: "iox2.Node", spec: ServiceSpec, timeout: float) -> None:
        self.spec = spec
        self.message = spec.message
        service = open_data(node, spec, timeout)
        self._port = _create("publisher", spec, service.publisher_builder())
        self._notifier = None
        if spec.notifies:
            event = open_event(node, spec, timeout)
            self._notifier = _create("notifier", spec, event.notifier_builder())

    def send(self, message: Any) -> None:
        """Publishes a copy of ``message`` and notifies the listeners."""
        if self._port is None:
            raise TeleopClientError(f"the publisher on {self.spec.name} is closed")
        if not isinstance(message, self.message):
            raise TypeError(
                f"{self.spec.name} carries {self.message.__name__}, "
                f"not {type(message).__name__}"
            )
        self._port.send_copy(message)
        if self._notifier is not None:
            self._notifier.notify()

    def close(self) -> None:
        """Releases the ports (also done when the group closes)."""
        for port in (self._notifier, self._port):
            if port is not None:
                port.delete()
        self._notifier = self._port = None
