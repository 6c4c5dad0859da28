"""Where the project's ``config/`` directory is.

Order: ``$CDPR_CONFIG_DIR``; the source checkout (``<repo>/config`` above this file); the
installed share directory ``share/cdpr_model/config`` of an ament install (colcon or a real
Jazzy install), found through ``AMENT_PREFIX_PATH`` without importing ament_index_python.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import yaml

from .errors import ConfigError


def config_dir() -> Path:
    env = os.environ.get("CDPR_CONFIG_DIR")
    if env:
        return Path(env)
    here = Path(__file__).resolve()
    for parent in here.parents:
        cand = parent / "config" / "robot"
        if cand.is_dir() and (parent / "config" / "scenarios").is_dir():
            return parent / "config"
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            cand = Path(prefix) / "share" / "cdpr_model" / "config"
            if cand.is_dir():
                return cand
    raise ConfigError("cannot find the cdpr config directory; set CDPR_CONFIG_DIR")


def config_path(*parts: str) -> Path:
    return config_dir().joinpath(*parts)


#: Default cap on a configuration file's size [bytes] (:func:`read_text_file`).
MAX_CONFIG_FILE_BYTES = 16 * 1024 * 1024


def read_file_bytes(path: str | Path, what: str, max_bytes: int = MAX_CONFIG_FILE_BYTES) -> bytes:
    """The bytes of a regular file of at most ``max_bytes`` bytes. Anything else — missing, a
    directory, a device or FIFO, unreadable, too large — is a :class:`ConfigError` naming
    ``what``, the path and the reason (never an OSError; a FIFO is never opened, so it cannot
    block)."""
    try:
        path = Path(path)
        if not path.exists():
            raise ConfigError(f"{what} not found: {path}")
        if path.is_dir():
            raise ConfigError(f"{what} {path} is a directory, not a file")
        if not path.is_file():
            raise ConfigError(f"{what} {path} is not a regular file (a device, FIFO or socket)")
        with path.open("rb") as f:
            data = f.read(max_bytes + 1)
    except ConfigError:
        raise
    except (OSError, ValueError) as exc:      # permissions, a name too long, an embedded NUL byte, ...
        raise ConfigError(f"{what} {str(path)!r} cannot be read: {exc}") from None
    if len(data) > max_bytes:
        raise ConfigError(f"{what} {path} is larger than {max_bytes} bytes: not a configuration file "
                          "(refused before parsing)")
    return data


def read_text_file(path: str | Path, what: str, max_bytes: int = MAX_CONFIG_FILE_BYTES) -> str:
    """:func:`read_file_bytes` decoded as UTF-8; a binary file is a :class:`ConfigError` too."""
    data = read_file_bytes(path, what, max_bytes)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{what} {path} is not UTF-8 text (byte {exc.start}: {exc.reason}): "
                          "a binary or corrupt file?") from None


def read_yaml(path: str | Path, what: str, max_bytes: int = MAX_CONFIG_FILE_BYTES) -> Any:
    """Parse a YAML file; anything but a readable YAML text file of at most ``max_bytes`` bytes is a
    :class:`ConfigError` naming ``what`` and the path (:func:`read_text_file`)."""
    text = read_text_file(path, what, max_bytes)
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {exc}") from None
    except RecursionError:
        raise ConfigError(f"{path}: not valid YAML: nested too deeply") from None
