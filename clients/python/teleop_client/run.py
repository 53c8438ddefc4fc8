"""Finding a run's iceoryx2 configuration.

``teleop run`` gives each run its own iceoryx2 prefix and root path, so
parallel runs never meet, and writes them to ``<run dir>/config/iceoryx2.toml``
(``RUN_CONFIG_FILE``) before it starts the group; it writes ``summary.json``
into the same directory when the run ends. A client reads that file, or
builds the same configuration from the prefix (``teleop set-gamma --prefix``
does the same).
"""

import os
from pathlib import Path
from typing import List, Optional, Union

import iceoryx2 as iox2

from .errors import ConfigInvalid, ConfigNotFound, RunNotFound
from .messages import MAX_PREFIX_LEN, PREFIX_ENV, ROOT_PATH_TEMPLATE, RUN_CONFIG_FILE

SUMMARY_FILE = "summary.json"
"""What the launcher writes into a run directory when the run has ended."""

PathLike = Union[str, "os.PathLike[str]"]


def config_path(run_dir: PathLike) -> Path:
    """The iceoryx2 configuration file of the run in ``run_dir``."""
    run = Path(run_dir)
    if not run.is_dir():
        raise RunNotFound(f"no run directory at {run}")
    path = run / RUN_CONFIG_FILE
    if not path.is_file():
        raise ConfigNotFound(
            f"{run} has no {RUN_CONFIG_FILE}: not a run directory of `teleop run`"
        )
    return path


def load_config(run_dir: PathLike) -> "iox2.config.Config":
    """The iceoryx2 configuration of the run in ``run_dir``."""
    path = config_path(run_dir)
    try:
        return iox2.config.from_file(iox2.FilePath.new(str(path.resolve())))
    except (iox2.ConfigCreationError, iox2.SemanticStringError) as e:
        raise ConfigInvalid(f"iceoryx2 cannot read {path}: {e!r}") from e


def prefix_config(prefix: Optional[str] = None) -> "iox2.config.Config":
    """The configuration of the run with iceoryx2 prefix ``prefix`` (default:
    ``$TELEOP_IOX_PREFIX``), as the runtime builds it."""
    prefix = prefix if prefix is not None else os.environ.get(PREFIX_ENV)
    if not prefix:
        raise ConfigInvalid(f"no prefix given and ${PREFIX_ENV} is not set")
    if len(prefix) > MAX_PREFIX_LEN:
        raise ConfigInvalid(
            f"prefix {prefix!r} is {len(prefix)} bytes, at most {MAX_PREFIX_LEN} work"
        )
    config = iox2.config.default()
    try:
        config.global_cfg.prefix = iox2.FileName.new(prefix)
        config.global_cfg.root_path = iox2.Path.new(ROOT_PATH_TEMPLATE.format(prefix=prefix))
    except iox2.SemanticStringError as e:
        raise ConfigInvalid(f"prefix {prefix!r} is no valid iceoryx2 prefix: {e!r}") from e
    return config


def prefix_of(config: "iox2.config.Config") -> str:
    """The iceoryx2 prefix of ``config``."""
    return config.global_cfg.prefix.to_string()


def runs(runs_dir: PathLike) -> List[Path]:
    """The run directories under ``runs_dir`` that have a configuration,
    newest first."""
    root = Path(runs_dir)
    if not root.is_dir():
        raise RunNotFound(f"no runs directory at {root}")
    found = [d for d in root.iterdir() if (d / RUN_CONFIG_FILE).is_file()]
    return sorted(found, key=lambda d: (d / RUN_CONFIG_FILE).stat().st_mtime, reverse=True)


def running_run(runs_dir: PathLike = "runs") -> Path:
    """The newest run under ``runs_dir`` that has not ended (no
    ``summary.json`` yet)."""
    for run in runs(runs_dir):
        if not (run / SUMMARY_FILE).exists():
            return run
    raise RunNotFound(f"no run under {runs_dir} is running (each has its {SUMMARY_FILE})")
