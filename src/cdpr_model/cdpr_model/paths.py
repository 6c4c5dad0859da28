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


def read_yaml(path: str | Path, what: str) -> Any:
    """Parse a YAML file; a missing file or bad YAML is a :class:`ConfigError` naming ``what`` and the path."""
    path = Path(path)
    try:
        return yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"{what} not found: {path}") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {exc}") from None
