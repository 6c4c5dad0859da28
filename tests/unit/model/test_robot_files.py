"""Robot files that are not robot files (issue 26, item 6): every way a file can fail to load is a
``ConfigError`` (code ``BAD_CONFIG``) naming the file and the reason — never a UnicodeDecodeError,
an IsADirectoryError or a minute of parsing — and values beyond the physical caps of
:mod:`cdpr_model.robot` are refused with the field and the cap."""
from __future__ import annotations

import copy
import os
import threading

import numpy as np
import pytest
import yaml

from cdpr_model import robot as R
from cdpr_model.errors import ConfigError
from cdpr_model.io.caspr import load_caspr, write_caspr
from cdpr_model.paths import config_path
from cdpr_model.robot import RobotModel
from cdpr_model.robot_files import load_robot


def _doc() -> dict:
    return yaml.safe_load(config_path("robot", "icra2021_8cable.yaml").read_text())


def _bad_config(spec, *needles: str) -> ConfigError:
    with pytest.raises(ConfigError) as err:
        load_robot(spec)
    assert err.value.code == "BAD_CONFIG"
    for n in needles:
        assert n in str(err.value), str(err.value)
    return err.value


def test_random_bytes(tmp_path):
    """Before: UnicodeDecodeError (exit 1 in every node)."""
    rng = np.random.default_rng(5)
    for name in ("robot.yaml", "robot"):
        path = tmp_path / name
        path.write_bytes(rng.integers(0, 256, 4096, dtype=np.uint8).tobytes())
        _bad_config(str(path), str(path), "not UTF-8 text")


def test_a_directory(tmp_path):
    """Before: IsADirectoryError (exit 1)."""
    d = tmp_path / "robots.yaml"
    d.mkdir()
    _bad_config(str(d), str(d), "is a directory")
    _bad_config(str(tmp_path) + "/", "is a directory")


def test_a_fifo_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "robot.yaml"
    os.mkfifo(fifo)
    result: list = []
    t = threading.Thread(target=lambda: result.append(pytest.raises(ConfigError, load_robot, str(fifo))), daemon=True)
    t.start()
    t.join(60.0)                                    # a generous timeout against a hang only
    assert result, "load_robot blocked on a FIFO"
    assert "not a regular file" in str(result[0].value)


def test_names_the_os_refuses():
    _bad_config("robot\0.yaml", "NUL byte")
    _bad_config("x" * 5000 + ".yaml", "cannot be read", "File name too long")


def test_100000_cables_are_refused_before_parsing(tmp_path):
    """Before: 52.7 s and 750 MB to load. Now the file size cap refuses it unparsed."""
    line = "- [1.0, 2.0, 3.0]\n"
    path = tmp_path / "huge.yaml"
    path.write_text("exit_points:\n" + line * 100_000 + "anchor_points:\n" + line * 100_000)
    assert path.stat().st_size > R.MAX_ROBOT_FILE_BYTES
    _bad_config(str(path), str(path), f"larger than {R.MAX_ROBOT_FILE_BYTES} bytes")


def test_the_cable_count_cap(tmp_path):
    doc = _doc()
    m = R.MAX_CABLES + 1
    angles = np.linspace(0, 2 * np.pi, m, endpoint=False)
    doc["exit_points"] = [[float(1.8 + 1.5 * np.cos(a)), float(2.1 + 1.5 * np.sin(a)), 2.7] for a in angles]
    doc["anchor_points"] = [[float(0.1 * np.cos(a)), float(0.1 * np.sin(a)), 0.0] for a in angles]
    path = tmp_path / "many.yaml"
    path.write_text(yaml.safe_dump(doc))
    assert path.stat().st_size < R.MAX_ROBOT_FILE_BYTES
    _bad_config(str(path), f"{m} cables, more than the cap of {R.MAX_CABLES}")
    doc["exit_points"], doc["anchor_points"] = doc["exit_points"][:R.MAX_CABLES], doc["anchor_points"][:R.MAX_CABLES]
    path.write_text(yaml.safe_dump(doc))
    assert load_robot(str(path)).num_cables == R.MAX_CABLES


CAPS = [  # (path in the document, value, field named, cap named)
    (("platform", "mass"), 1e308, "platform.mass", "1e+06 kg"),
    (("platform", "mass"), 2e6, "platform.mass", "1e+06 kg"),
    (("tension", "max"), 1e300, "tension.max", "1e+09 N"),
    (("gravity",), 1e5, "gravity", "100 m/s^2"),
    (("platform", "size"), [0.28, 1e9, 0.1], "platform.size", "10000 m"),
    (("platform", "size"), [0.28, 1e-9, 0.1], "platform.size", "1e-06 m"),
    (("platform", "center_of_mass"), [0.0, 0.0, 1e7], "platform.center_of_mass", "10000 m"),
    (("platform", "inertia"), [[1e20, 0, 0], [0, 1, 0], [0, 0, 1]], "platform.inertia", "1e+15"),
    (("frame", "max"), [3.67, 4.24, 1e6], "frame.max", "10000 m"),
    (("cable", "radius"), 2.0, "cable.radius", "1 m"),
    (("cable", "max_speed"), 1e9, "cable.max_speed", "1000"),
    (("cable", "max_acceleration"), 1e9, "cable.max_acceleration", "100000"),
    (("characteristic_length",), 1e9, "characteristic_length", "10000 m"),
    (("task_wrenches",), [[0, 0, -1e20, 0, 0, 0]], "task_wrenches", "1e+12"),
]


@pytest.mark.parametrize("keys,value,field,cap", CAPS, ids=[f"{c[2]}={c[1]}" for c in CAPS])
def test_physical_caps(tmp_path, keys, value, field, cap):
    doc = copy.deepcopy(_doc())
    d = doc
    for k in keys[:-1]:
        d = d.setdefault(k, {})
    d[keys[-1]] = value
    path = tmp_path / "capped.yaml"
    path.write_text(yaml.safe_dump(doc))
    _bad_config(str(path), str(path), f"'{field}'", cap)


def test_exit_points_far_away(tmp_path):
    doc = _doc()
    doc["exit_points"][0] = [1e12, 0.0, 2.7]
    path = tmp_path / "far.yaml"
    path.write_text(yaml.safe_dump(doc))
    _bad_config(str(path), "'exit_points'", "10000 m")


def test_margins_stay_finite_at_the_caps():
    """The caps are where the numbers still hold: a robot at the mass, gravity and tension caps
    (and one of a microgram) has finite margins at its reference pose. Where the sign is known it
    is right: the shipped robot holds its 55 N with t_max = 86 N, so by homogeneity (W t = w scales)
    1e8 N needs t_max ~ 1.6e8 N: t_max = 1e9 N holds it, 86 N does not."""
    for mass, gravity, t_min, t_max, feasible in ((R.MAX_MASS, R.MAX_GRAVITY, 1.0, R.MAX_TENSION, True),
                                                  (1e-9, 9.81, 0.0, R.MAX_TENSION, None),
                                                  (R.MAX_MASS, 9.81, 1.0, 86.0, False)):
        doc = _doc()
        doc["platform"]["mass"], doc["gravity"], doc["tension"] = mass, gravity, {"min": t_min, "max": t_max}
        robot = RobotModel.from_dict(doc)
        ms = robot.margins(robot.reference_pose)
        for v in (ms.capacity, ms.capacity_raw, ms.dexterity, ms.global_index):
            assert np.all(np.isfinite(v)), (mass, v)
        if feasible is not None:
            assert bool(ms.wrench_feasible[0]) is feasible


def test_caspr_files_that_are_not_xml(tmp_path):
    good = write_caspr(RobotModel.default(), tmp_path / "good", name="r")
    bodies, cables = good
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "r_bodies.xml").write_bytes(os.urandom(2048))
    for spec, needle in ((f"caspr:{bad / 'r_bodies.xml'},{cables}", "not valid XML"),
                         (f"caspr:{tmp_path},{cables}", "is a directory"),
                         (f"caspr:{bodies},{tmp_path}", "is a directory")):
        _bad_config(spec, needle)
    heavy = tmp_path / "heavy"
    heavy.mkdir()
    text = bodies.read_text().replace(f"<mass>{float(RobotModel.default().mass)!r}</mass>", "<mass>1e308</mass>")
    assert "1e308" in text
    (heavy / "r_bodies.xml").write_text(text)
    with pytest.raises(ConfigError, match="platform.mass"):
        load_caspr(heavy / "r_bodies.xml", cables)
