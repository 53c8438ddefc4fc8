"""What can go wrong between a Python client and a running group."""


class TeleopClientError(Exception):
    """Base of every error of the client."""


class RunNotFound(TeleopClientError):
    """The run directory does not exist, or no run of a runs directory is
    running."""


class ConfigNotFound(TeleopClientError):
    """The run directory has no ``config/iceoryx2.toml`` (not a run directory,
    or written by a launcher older than the file)."""


class ConfigInvalid(TeleopClientError):
    """iceoryx2 cannot read the run's configuration, or the prefix makes none."""


class UnknownService(TeleopClientError):
    """The name is no service of the process graph (see ``SERVICES``)."""


class ServiceNotAvailable(TeleopClientError):
    """The service does not exist (yet): no group runs under this
    configuration, or it has not created the service before the timeout."""


class PortUnavailable(TeleopClientError):
    """The service refused a port: its publishers (two at most, see
    ``MAX_PUBLISHERS``) or subscribers are all taken."""
