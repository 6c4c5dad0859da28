"""CASPR model import and export (single rigid platform, ideal cables).

CASPR (the Cable-robot Analysis and Simulation Platform for Research, darwinlau/CASPR on
GitHub) describes a robot with two XML files:

* ``<robot>_bodies.xml``: ``<links>`` of ``<link_rigid>`` elements. Each link has a ``<joint
  type=…>``, ``<physical>`` (``mass`` [kg], ``com_location`` [m] in the link frame,
  ``end_location``, ``<inertia ref="com">`` with ``Ixx Iyy Izz Ixy Ixz Iyz`` [kg m²]) and a
  ``<parent>`` (link number + location).
* ``<robot>_cables.xml``: ``<cables default_cable_set=…>`` of ``<cable_set id=…>`` elements,
  each a list of ``<cable_ideal name=… attachment_reference="joint"|"com">`` with
  ``<properties>`` (``force_min``, ``force_max`` [N]) and ``<attachments>``: one attachment on
  link 0 (the base: exit point A_i) and one on link 1 (the platform: anchor B_i), locations
  relative to the link's joint frame or to its centre of mass.

This reader supports the spatial single-rigid-body models (SCDM, one ``link_rigid`` with a
6-DoF joint such as ``SPATIAL_EULER_XYZ`` / ``SPATIAL_QUATERNION``, parent 0 at the origin),
any cable count m ≥ n (m = n = 6: suspended robots such as FAST and the NIST RoboCrane, whose
tensions gravity determines), the planar ones (``PLANAR_XY``/``_YZ``/``_XZ``: 3 DoF, and
``P_XY``: 2 DoF, loaded with ``motion`` planar_xy, …, translational_xy and ``plane_offset``,
P's coordinate along the plane's normal; the frame box is the platform's thickness about the
plane), ideal straight cables from the base to the platform (elastic cable types,
``ELASTIC_CABLES``, are read as ideal ones, with a note), and, for cable sets with
``<base_rotating_pulley>`` exit points, swivelling exit pulleys (:mod:`cdpr_model.pulleys`:
the fixed location is the entry point D_i = our exit point, ``cable_entry_vector`` the axis,
``pulley_radius`` ρ_i; also listed in :attr:`CasprModel.pulleys`). Anything else — several
links, cables routed through intermediate links, other joints (spherical ``S_EULER_XYZ``, …),
passive springs and other cable types — is a :class:`~cdpr_model.errors.ConfigError` that says what is not
supported.

Conventions of the resulting :class:`~cdpr_model.robot.RobotModel`:

* F_b is CASPR's base frame; F_p has CASPR's platform axes with its origin P moved to the
  centre of the anchors' bounding box (our collision model puts the platform box around P);
  the offset of CASPR's joint origin from P is :attr:`CasprModel.joint_offset`, so a CASPR
  pose (position q_p of the joint origin) is our pose with position q_p + R·(−joint_offset).
* The platform box is the anchors' bounding box, each side at least ``min_platform_size``.
* The frame box spans the exit points in x and y; in z from min(0, lowest exit point) (the
  floor at z = 0 for suspended robots) to the highest exit point. ``frame`` overrides it.
* Cable speed and acceleration limits are not part of CASPR models: the defaults of
  :class:`RobotModel` apply unless given.
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

import numpy as np
from numpy.typing import NDArray

from ..errors import ConfigError
from ..paths import read_file_bytes
from ..wrench_model import MOTIONS

if TYPE_CHECKING:  # pragma: no cover
    from ..robot import RobotModel

#: Joint types of CASPR that give the platform the 6 DoF our model assumes.
SPATIAL_JOINTS = ("SPATIAL_EULER_XYZ", "SPATIAL_QUATERNION", "SPATIAL_ZYX", "SPATIAL_EULER_ZYX")
#: Planar joint types of CASPR and the platform motion they load into (RobotModel.motion):
#: PLANAR_XY moves in x, y and turns about z (3 DoF); P_XY translates in x, y only (2 DoF).
PLANAR_JOINTS = {"PLANAR_XY": "planar_xy", "PLANAR_YZ": "planar_yz", "PLANAR_XZ": "planar_xz",
                 "P_XY": "translational_xy"}
#: Actuated elastic cable types, read as ideal cables (kinematics and statics are those of an
#: ideal cable; their stiffness model is not used, and the model's notes say so).
ELASTIC_CABLES = ("cable_linear_spring", "cable_vsd_torsion_spring", "cable_vsd_flexure_linear")


@dataclass(frozen=True)
class PulleyData:
    """A ``<base_rotating_pulley>`` exit of one cable: fixed location [m], radius [m], entry axis."""

    cable: int
    fixed_location: NDArray[np.float64]
    radius: float
    entry_vector: NDArray[np.float64]


@dataclass(frozen=True)
class CasprModel:
    """What was read: the robot description dict (for :meth:`RobotModel.from_dict`) and facts."""

    description: dict[str, Any]
    cable_set: str
    link_name: str
    joint_type: str
    joint_offset: NDArray[np.float64]          # CASPR joint origin relative to our P, in F_p [m]
    pulleys: tuple[PulleyData, ...] = field(default_factory=tuple)

    def robot(self) -> "RobotModel":
        """The :class:`~cdpr_model.robot.RobotModel`."""
        from ..robot import RobotModel
        return RobotModel.from_dict(self.description, source=self.description.get("source", "<caspr>"))


#: Largest CASPR XML file [bytes] read (the shipped ones are a few KB): refused before parsing.
MAX_CASPR_FILE_BYTES = 4 * 1024 * 1024


def _parse(path: Path, what: str) -> ET.Element:
    """The root element of a CASPR XML file; a missing, unreadable, oversized or non-XML file is a
    :class:`ConfigError` naming the file and the reason (:func:`~cdpr_model.paths.read_file_bytes`)."""
    data = read_file_bytes(path, f"CASPR {what} file", MAX_CASPR_FILE_BYTES)
    try:
        return ET.fromstring(data)
    except ET.ParseError as exc:
        raise ConfigError(f"{path}: not valid XML: {exc}") from None
    except (ValueError, RecursionError) as exc:        # e.g. an entity expansion refused by expat
        raise ConfigError(f"{path}: not a usable XML file: {type(exc).__name__}: {exc}") from None


def _vector(text: str | None, n: int, where: str) -> NDArray[np.float64]:
    parts = (text or "").split()
    try:
        vals = np.array([float(p) for p in parts], dtype=np.float64)
    except ValueError:
        raise ConfigError(f"{where}: expected {n} numbers, got {text!r}") from None
    if vals.shape != (n,) or not np.all(np.isfinite(vals)):
        raise ConfigError(f"{where}: expected {n} finite numbers, got {text!r}")
    return vals


def _number(elem: ET.Element | None, tag: str, where: str, default: float | None = None) -> float:
    child = None if elem is None else elem.find(tag)
    if child is None or child.text is None or not child.text.strip():
        if default is None:
            raise ConfigError(f"{where}: missing <{tag}>")
        return default
    try:
        val = float(child.text)
    except ValueError:
        raise ConfigError(f"{where}: <{tag}> is not a number: {child.text!r}") from None
    if not math.isfinite(val):
        raise ConfigError(f"{where}: <{tag}> must be finite, got {child.text!r}")
    return val


def _read_body(root: ET.Element, src: str) -> tuple[str, str, float, NDArray[np.float64], NDArray[np.float64]]:
    links = root if root.tag == "links" else root.find("links")
    if links is None:
        raise ConfigError(f"{src}: no <links> element (is this a CASPR bodies file?)")
    bodies = [e for e in links if isinstance(e.tag, str)]
    rigid = [e for e in bodies if e.tag == "link_rigid"]
    if len(bodies) != 1 or len(rigid) != 1:
        kinds = sorted({e.tag for e in bodies})
        raise ConfigError(f"{src}: only single-rigid-body (SCDM) models are supported; found {len(bodies)} "
                          f"link element(s) ({', '.join(kinds) or 'none'}) — multi-link models are not")
    link = rigid[0]
    name = link.get("name", "platform")
    where = f"{src}: link_rigid {name!r}"
    if link.get("num", "1").strip() != "1":
        raise ConfigError(f"{where}: the platform must be link number 1, got num={link.get('num')!r}")
    joint = link.find("joint")
    jtype = "" if joint is None else (joint.get("type") or "").strip()
    if jtype not in SPATIAL_JOINTS and jtype not in PLANAR_JOINTS:
        raise ConfigError(f"{where}: joint type {jtype or '(none)'!r} is not supported; a spatial 6-DoF joint "
                          f"({', '.join(SPATIAL_JOINTS)}) or a planar one ({', '.join(PLANAR_JOINTS)}) is required")
    parent = link.find("parent")
    if parent is not None:
        pnum = (parent.findtext("num") or "0").strip()
        ploc = _vector(parent.findtext("location") or "0 0 0", 3, where + " <parent><location>")
        if pnum != "0" or np.any(ploc != 0.0):
            raise ConfigError(f"{where}: the platform's parent must be the base (0) at the origin; "
                              f"got num {pnum}, location {ploc.tolist()}")
    phys = link.find("physical")
    if phys is None:
        raise ConfigError(f"{where}: missing <physical>")
    mass = _number(phys, "mass", where + " <physical>")
    com = _vector(phys.findtext("com_location"), 3, where + " <com_location>")
    inertia_el = phys.find("inertia")
    if inertia_el is None:
        raise ConfigError(f"{where}: missing <inertia>")
    ref = (inertia_el.get("ref") or "com").strip()
    iw = where + " <inertia>"
    ixx, iyy, izz = (_number(inertia_el, k, iw) for k in ("Ixx", "Iyy", "Izz"))
    ixy, ixz, iyz = (_number(inertia_el, k, iw, 0.0) for k in ("Ixy", "Ixz", "Iyz"))
    inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    if ref == "joint":
        # parallel-axis theorem back to the centre of mass
        inertia = inertia - mass * (float(com @ com) * np.eye(3) - np.outer(com, com))
    elif ref != "com":
        raise ConfigError(f"{iw}: ref={ref!r} is not supported (com or joint)")
    return name, jtype, mass, com, inertia


def _select_set(root: ET.Element, cable_set: str | None, src: str) -> tuple[str, ET.Element]:
    if root.tag != "cables":
        raise ConfigError(f"{src}: no <cables> root element (is this a CASPR cables file?)")
    sets = {s.get("id"): s for s in root.findall("cable_set")}
    if not sets:
        raise ConfigError(f"{src}: no <cable_set>")
    wanted = cable_set or root.get("default_cable_set") or next(iter(sets))
    if wanted not in sets:
        raise ConfigError(f"{src}: cable set {wanted!r} not found; available: {', '.join(map(str, sets))}")
    return ("" if wanted is None else wanted), sets[wanted]


def _read_cables(cset: ET.Element, com: NDArray[np.float64], src: str, elastic: list[str] | None = None
                 ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64],
                            tuple["PulleyData", ...]]:
    """Exit points, anchors, force bounds and pulleys of a cable set; the names of elastic
    cables read as ideal ones are appended to ``elastic``."""
    exits: list[NDArray[np.float64]] = []
    anchors: list[NDArray[np.float64]] = []
    fmin: list[float] = []
    fmax: list[float] = []
    pulleys: list[PulleyData] = []
    for k, cable in enumerate(e for e in cset if isinstance(e.tag, str)):
        name = cable.get("name", str(k + 1))
        where = f"{src}: cable {name!r}"
        if cable.tag in ELASTIC_CABLES and elastic is not None:
            elastic.append(f"{name} ({cable.tag})")
        elif cable.tag.startswith("cable_passive"):
            raise ConfigError(f"{where}: cable type <{cable.tag}> is not supported: a passive spring has no "
                              f"actuated tension (cable_ideal, or {', '.join(ELASTIC_CABLES)} read as ideal)")
        elif cable.tag != "cable_ideal":
            raise ConfigError(f"{where}: cable type <{cable.tag}> is not supported (cable_ideal, or "
                              f"{', '.join(ELASTIC_CABLES)} read as ideal)")
        ref = (cable.get("attachment_reference") or "joint").strip()
        if ref not in ("joint", "com"):
            raise ConfigError(f"{where}: attachment_reference={ref!r} is not supported (joint or com)")
        props = cable.find("properties")
        fmin.append(_number(props, "force_min", where + " <properties>", 0.0))
        fmax.append(_number(props, "force_max", where + " <properties>"))
        atts = cable.find("attachments")
        items = [] if atts is None else [e for e in atts if isinstance(e.tag, str)]
        if len(items) > 2:
            raise ConfigError(f"{where}: {len(items)} attachments; cables routed through intermediate points or "
                              f"links are not supported (one on the base, link 0, and one on the platform, link 1)")
        base, plat = None, None
        for item in items:
            if item.tag == "base_rotating_pulley":
                if base is not None:
                    raise ConfigError(f"{where}: more than one base attachment")
                loc = _vector(item.findtext("fixed_location"), 3, where + " <fixed_location>")
                radius = _number(item, "pulley_radius", where + " <base_rotating_pulley>")
                entry = _vector(item.findtext("cable_entry_vector") or "0 0 1", 3, where + " <cable_entry_vector>")
                pulleys.append(PulleyData(k, loc, radius, entry))
                base = loc
                continue
            if item.tag != "attachment":
                raise ConfigError(f"{where}: attachment element <{item.tag}> is not supported")
            link = (item.findtext("link") or "").strip()
            loc = _vector(item.findtext("location"), 3, where + f" attachment on link {link}")
            if link == "0":
                if base is not None:
                    raise ConfigError(f"{where}: more than one attachment on the base")
                base = loc
            elif link == "1":
                if plat is not None:
                    raise ConfigError(f"{where}: more than one attachment on the platform")
                plat = loc + com if ref == "com" else loc
            else:
                raise ConfigError(f"{where}: attachment on link {link!r}; only base (0) and platform (1) exist")
        if len(items) != 2 or base is None or plat is None:
            raise ConfigError(f"{where}: a cable must run from the base (link 0) to the platform (link 1) with "
                              f"exactly two attachments; routings through intermediate points are not supported")
        exits.append(base)
        anchors.append(plat)
    if not exits:
        raise ConfigError(f"{src}: the cable set has no cables")
    return np.array(exits), np.array(anchors), np.array(fmin), np.array(fmax), tuple(pulleys)


def read_caspr(bodies: str | Path, cables: str | Path | None = None, *, cable_set: str | None = None,
               name: str | None = None, frame: tuple[Sequence[float], Sequence[float]] | None = None,
               min_platform_size: float = 0.02, overrides: dict[str, Any] | None = None) -> CasprModel:
    """Read a CASPR SCDM model. ``cables`` None = ``<robot>_cables.xml`` beside ``<robot>_bodies.xml``.

    ``overrides`` are merged into the robot description (e.g. ``{"cable": {"max_speed": 1.0}}``,
    ``{"tension": {"min": 5.0}}``). Tension bounds: CASPR gives them per cable; our model has
    one pair, so the largest ``force_min`` and the smallest ``force_max`` are taken (the
    conservative choice), and a model whose cables differ says so in ``description["notes"]``.
    """
    bodies = Path(bodies)
    if cables is None:
        stem = bodies.name
        if not stem.endswith("_bodies.xml"):
            raise ConfigError(f"{bodies}: cannot infer the cables file (expected <robot>_bodies.xml); give it")
        cables = bodies.with_name(stem[: -len("_bodies.xml")] + "_cables.xml")
    cables = Path(cables)
    link_name, jtype, mass, com_joint, inertia = _read_body(_parse(bodies, "bodies"), str(bodies))
    set_id, cset = _select_set(_parse(cables, "cables"), cable_set, str(cables))
    elastic: list[str] = []
    exits, anchors_joint, fmin, fmax, pulleys = _read_cables(cset, com_joint, str(cables), elastic)
    # (the cable count against the platform's DoF, m >= n, is RobotModel's check)
    lo, hi = anchors_joint.min(axis=0), anchors_joint.max(axis=0)
    centre = 0.5 * (lo + hi)
    size = np.maximum(hi - lo, min_platform_size)
    anchors = anchors_joint - centre
    com = com_joint - centre
    motion = PLANAR_JOINTS.get(jtype, "spatial")
    normal = MOTIONS[motion].normal
    if frame is None:
        fmin_box = exits.min(axis=0)
        fmax_box = exits.max(axis=0)
        if normal is None:
            fmin_box[2] = min(0.0, float(exits[:, 2].min()))
        else:       # a planar robot: P stays in its plane (the joint's, through the base origin)
            fmin_box[normal] = centre[normal] - 0.5 * size[normal]
            fmax_box[normal] = centre[normal] + 0.5 * size[normal]
    else:
        fmin_box, fmax_box = (np.asarray(v, dtype=np.float64) for v in frame)
    notes = []
    if elastic:
        notes.append(f"elastic cables read as ideal ones (their stiffness is not modelled): {', '.join(elastic)}")
    if np.ptp(fmin) > 0 or np.ptp(fmax) > 0:
        notes.append(f"per-cable tension bounds differ (min {fmin.tolist()}, max {fmax.tolist()}); "
                     "the most conservative pair is used")
    robot_name = name or bodies.name.replace("_bodies.xml", "")
    desc: dict[str, Any] = {
        "name": robot_name,
        "source": f"caspr:{bodies}",
        "frame": {"min": fmin_box.tolist(), "max": fmax_box.tolist()},
        "exit_points": exits.tolist(),
        "anchor_points": anchors.tolist(),
        "platform": {"size": size.tolist(), "mass": mass, "inertia": inertia.tolist(),
                     "center_of_mass": com.tolist()},
        "tension": {"min": float(fmin.max()), "max": float(fmax.min())},
    }
    if normal is not None:
        desc["motion"] = motion
        desc["plane_offset"] = float(centre[normal])
    if pulleys:
        if len(pulleys) != exits.shape[0]:
            raise ConfigError(f"{cables}: cable set {set_id!r} mixes pulley and point exits; not supported")
        desc["pulleys"] = {"radius": [p.radius for p in pulleys], "axis": [p.entry_vector.tolist() for p in pulleys]}
    if notes:
        desc["notes"] = notes
    for key, val in (overrides or {}).items():
        if isinstance(val, dict) and isinstance(desc.get(key), dict):
            desc[key] = {**desc[key], **val}
        else:
            desc[key] = val
    return CasprModel(desc, set_id, link_name, jtype, -centre, pulleys)


def load_caspr(bodies: str | Path, cables: str | Path | None = None, **kwargs: Any) -> "RobotModel":
    """:func:`read_caspr` → :class:`~cdpr_model.robot.RobotModel`."""
    return read_caspr(bodies, cables, **kwargs).robot()


def _fmt(v: Sequence[float] | NDArray[np.float64]) -> str:
    return " ".join(repr(float(x)) for x in v)


def write_caspr(robot: Any, directory: str | Path, *, name: str | None = None) -> tuple[Path, Path]:
    """Write ``robot`` as a CASPR SCDM model (``<name>_bodies.xml``, ``<name>_cables.xml``).

    Anchors are written relative to the joint frame = our P; values round-trip exactly
    (``repr`` of each float). Returns the two paths.
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    name = name or robot.name
    links = ET.Element("links", display_range=_fmt(np.ravel(np.column_stack([robot.frame_min, robot.frame_max]))))
    link = ET.SubElement(links, "link_rigid", num="1", name=name)
    motion = getattr(robot, "motion", "spatial")
    joint = {v: k for k, v in PLANAR_JOINTS.items()}.get(motion, "SPATIAL_EULER_XYZ")
    ET.SubElement(link, "joint", type=joint)
    # a CASPR planar joint moves in the plane through the base origin: P's offset from it goes
    # into the attachments (the reader puts P back at the anchors' centre)
    lift = np.zeros(3)
    normal = MOTIONS[motion].normal if motion in MOTIONS else None
    if normal is not None:
        lift[normal] = float(getattr(robot, "plane_offset", 0.0))
    phys = ET.SubElement(link, "physical")
    ET.SubElement(phys, "mass").text = repr(float(robot.mass))
    ET.SubElement(phys, "com_location").text = _fmt(robot.center_of_mass)
    ET.SubElement(phys, "end_location").text = "0.0 0.0 0.0"
    inertia = ET.SubElement(phys, "inertia", ref="com")
    iner = np.asarray(robot.inertia)
    for tag, (i, j) in (("Ixx", (0, 0)), ("Iyy", (1, 1)), ("Izz", (2, 2)), ("Ixy", (0, 1)), ("Ixz", (0, 2)),
                        ("Iyz", (1, 2))):
        ET.SubElement(inertia, tag).text = repr(float(iner[i, j]))
    parent = ET.SubElement(link, "parent")
    ET.SubElement(parent, "num").text = "0"
    ET.SubElement(parent, "location").text = "0.0 0.0 0.0"
    cables = ET.Element("cables", default_cable_set="original")
    cset = ET.SubElement(cables, "cable_set", id="original")
    for i in range(robot.num_cables):
        cab = ET.SubElement(cset, "cable_ideal", name=f"cable {i + 1}", attachment_reference="joint")
        props = ET.SubElement(cab, "properties")
        ET.SubElement(props, "force_min").text = repr(float(robot.t_min))
        ET.SubElement(props, "force_max").text = repr(float(robot.t_max))
        atts = ET.SubElement(cab, "attachments")
        for link_no, loc in (("0", robot.exit_points[i]), ("1", robot.anchor_points[i] + lift)):
            att = ET.SubElement(atts, "attachment")
            ET.SubElement(att, "link").text = link_no
            ET.SubElement(att, "location").text = _fmt(loc)
    paths = (directory / f"{name}_bodies.xml", directory / f"{name}_cables.xml")
    for root, path in ((ET.Element("bodies_system"), paths[0]), (cables, paths[1])):
        if root.tag == "bodies_system":
            root.append(links)
        ET.indent(root)
        ET.ElementTree(root).write(path, encoding="utf-8", xml_declaration=True)
    return paths
