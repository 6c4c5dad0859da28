"""One way to name a robot: ``load_robot(spec)`` for nodes, tools and benches.

``spec`` forms (the ``robot_file`` parameter of every node takes the same):

* ``""`` — the default robot, ``config/robot/icra2021_8cable.yaml``;
* a name without a path separator or suffix, e.g. ``cogiro`` — ``config/robot/<name>.yaml``
  (:func:`available_robots` lists them);
* a path to a robot YAML file;
* ``caspr:<robot>_bodies.xml`` (the cables file beside it), ``caspr:<bodies.xml>,<cables.xml>``,
  optionally followed by ``#<cable_set>`` — a CASPR SCDM model (:mod:`cdpr_model.io.caspr`).
"""
from __future__ import annotations

from pathlib import Path

from .errors import CdprError, ConfigError
from .paths import config_path
from .robot import RobotModel

CASPR_PREFIX = "caspr:"


def available_robots() -> list[str]:
    """Names of the robot files shipped in ``config/robot/``."""
    return sorted(p.stem for p in config_path("robot").glob("*.yaml"))


def load_robot(spec: str | Path | None = "") -> RobotModel:
    """The robot named by ``spec`` (see the module docstring); a clear :class:`ConfigError`
    (code ``BAD_CONFIG``, naming the file and the reason) for every way it can fail to load:
    missing, a directory or device, unreadable, binary, too large, bad YAML/XML, a field out of
    its range (the physical caps of :mod:`cdpr_model.robot`)."""
    try:
        return _load_robot(spec)
    except CdprError:
        raise
    except (OSError, ValueError, TypeError, RecursionError, MemoryError) as exc:   # never a traceback
        raise ConfigError(f"robot {str(spec)!r} cannot be loaded: {type(exc).__name__}: {exc}") from None


def require_spatial(robot: RobotModel, user: str) -> RobotModel:
    """``robot`` if it moves in space (6 DoF); a planar robot (:attr:`RobotModel.planar`: margins
    and workspace maps only) is a :class:`ConfigError` with code ``PLANAR_ROBOT`` naming ``user``
    (the planner, the controller: they plan and simulate spatial motions)."""
    if robot.planar:
        raise ConfigError(f"robot {robot.name!r} is planar ({robot.motion}, {robot.dof} DoF): {user} works on "
                          f"spatial robots only; a planar robot has margins and workspace maps "
                          f"(workspace_map, docs/robot_model.md 'Planar robots')", code="PLANAR_ROBOT")
    return robot


def _load_robot(spec: str | Path | None) -> RobotModel:
    text = "" if spec is None else str(spec).strip()
    if not text:
        return RobotModel.default()
    if text.startswith(CASPR_PREFIX):
        from .io.caspr import load_caspr
        body = text[len(CASPR_PREFIX):]
        body, _, cable_set = body.partition("#")
        files = [f for f in body.split(",") if f]
        if not files or len(files) > 2:
            raise ConfigError(f"robot {text!r}: expected caspr:<bodies.xml>[,<cables.xml>][#<cable_set>]")
        return load_caspr(files[0], files[1] if len(files) == 2 else None, cable_set=cable_set or None)
    if "\0" in text:
        raise ConfigError(f"robot {text!r}: a file name cannot contain a NUL byte")
    path = Path(text)
    if path.suffix in (".yaml", ".yml") or "/" in text or path.exists():
        return RobotModel.from_yaml(path)
    known = available_robots()
    if text not in known:
        raise ConfigError(f"unknown robot {text!r}: not a file, and config/robot/ has {', '.join(known)}")
    return RobotModel.from_yaml(config_path("robot", text + ".yaml"))
