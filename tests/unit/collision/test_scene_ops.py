"""The versioned scene: every refusal code, all or nothing, versions, changed ids, adopt()."""
from __future__ import annotations

import numpy as np
import pytest

from cdpr_model import RobotModel, Scene
from cdpr_model.scene_ops import SceneCode, SceneOp, SceneOperation as Op, VersionedScene, same_obstacle

ID = [0.0, 0.0, 0.0, 1.0]
TET_V = [[0, 0, 0], [0.2, 0, 0], [0, 0.2, 0], [0, 0, 0.2]]
TET_T = [[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]]


def box(oid, pos, size=0.2, **kw):
    return {"id": oid, "shape": "box", "dimensions": [size, size, size], "position": list(pos), **kw}


def tet(oid, pos, vertices=TET_V, triangles=TET_T):
    return {"id": oid, "mesh": {"vertices": vertices, "triangles": triangles}, "position": list(pos),
            "orientation": ID}


@pytest.fixture
def live():
    return VersionedScene(Scene.load("icra2021", RobotModel.default()))


def _state(vs):
    return vs.version, [(o.id, o.pose.tobytes()) for o in vs.scene.obstacles], vs.scene


def test_codes_match_the_interface_contract():
    from pathlib import Path
    srv = (Path(__file__).resolve().parents[3] / "src/cdpr_interfaces/srv/ApplyScene.srv").read_text()
    msg = (Path(__file__).resolve().parents[3] / "src/cdpr_interfaces/msg/SceneOperation.msg").read_text()
    for code in SceneCode:
        assert f"int32 {code.name}={int(code)}" in srv
    for op in SceneOp:
        assert f"uint8 {op.name}={int(op)}" in msg


def test_add_move_remove_round_trip_with_versions(live):
    start = live.scene.start
    assert live.version == 1
    r = live.apply([Op.add(box("crate", [0.6, 3.6, 1.8]))], platform_pose=start)
    assert r.applied and r.version == 2 and r.codes == (0,) and r.changed == ("crate",) and not r.removed
    assert live.scene.obstacle("crate") is not None and len(live.scene.obstacles) == 19
    r = live.apply([Op.move("crate", [0.7, 3.5, 1.9, *ID])], platform_pose=start)
    assert r.applied and r.version == 3 and r.changed == ("crate",)
    np.testing.assert_allclose(live.scene.obstacle("crate").pose[:3], [0.7, 3.5, 1.9])
    r = live.apply([Op.remove("crate"), Op.remove("box_01")], platform_pose=start)
    assert r.applied and r.version == 4 and set(r.removed) == {"crate", "box_01"} and not r.changed
    assert len(live.scene.obstacles) == 17
    # the scene the checks use is the new one: the removed box no longer blocks anything
    p = np.array([*live.initial.obstacle("box_01").pose[:3], *ID])
    assert any(h.second == "box_01" for h in live.initial.collisions(p))
    assert not any(h.second == "box_01" for h in live.scene.collisions(p))


def test_replace_all_then_operations_on_top(live):
    r = live.apply([Op.replace_all(box("only", [0.6, 3.6, 1.8])), Op.add(box("two", [3.0, 3.6, 1.8]))],
                   platform_pose=live.scene.start)
    assert r.applied and [o.id for o in live.scene.obstacles] == ["only", "two"]
    assert len(r.removed) == 18 and set(r.changed) == {"only", "two"}
    r = live.apply([Op.replace_all()])
    assert r.applied and live.scene.obstacles == [] and r.version == 3


def test_empty_request_changes_nothing(live):
    before = _state(live)
    r = live.apply([])
    assert r.applied and r.codes == () and _state(live) == before


# one refusal per case: (operations, expected codes)
def _cases(start):
    p = list(start[:3])
    return {
        "unknown id (remove)": ([Op.remove("nope")], [SceneCode.UNKNOWN_ID]),
        "unknown id (move)": ([Op.move("nope", [1, 1, 1, *ID])], [SceneCode.UNKNOWN_ID]),
        "duplicate id (scene)": ([Op.add(box("box_01", [0.6, 3.6, 1.8]))], [SceneCode.DUPLICATE_ID]),
        "duplicate id (request)": ([Op.add(box("x", [0.6, 3.6, 1.8])), Op.add(box("x", [3.0, 3.6, 1.8]))],
                                   [SceneCode.NOT_APPLIED, SceneCode.DUPLICATE_ID]),
        "negative size": ([Op.add(box("x", [0.6, 3.6, 1.8], size=-0.2))], [SceneCode.MALFORMED_SHAPE]),
        "unknown primitive": ([Op.add({"id": "x", "shape": 7, "dimensions": [1], "position": [1, 1, 1]})],
                              [SceneCode.MALFORMED_SHAPE]),
        "wrong dimension count": ([Op.add({"id": "x", "shape": "box", "dimensions": [1, 1], "position": [1, 1, 1]})],
                                  [SceneCode.MALFORMED_SHAPE]),
        "NaN position": ([Op.add(box("x", [np.nan, 3.6, 1.8]))], [SceneCode.MALFORMED_SHAPE]),
        "non-unit quaternion": ([Op.add(box("x", [0.6, 3.6, 1.8], orientation=[0, 0, 0, 0.5]))],
                                [SceneCode.MALFORMED_SHAPE]),
        "bad move pose": ([Op.move("box_01", [1, 1, np.inf, *ID])], [SceneCode.MALFORMED_SHAPE]),
        "NaN vertices": ([Op.add(tet("m", [0.6, 3.6, 1.8], vertices=[[0, 0, np.nan]] + TET_V[1:]))],
                         [SceneCode.MALFORMED_MESH]),
        "empty mesh": ([Op.add(tet("m", [0.6, 3.6, 1.8], triangles=np.zeros((0, 3), dtype=int)))],
                       [SceneCode.MALFORMED_MESH]),
        "index out of range": ([Op.add(tet("m", [0.6, 3.6, 1.8], triangles=[[0, 1, 9]]))], [SceneCode.MALFORMED_MESH]),
        "only degenerate triangles": ([Op.add(tet("m", [0.6, 3.6, 1.8], triangles=[[0, 0, 1], [1, 2, 2]]))],
                                      [SceneCode.MALFORMED_MESH]),
        "a million triangles": ([Op.add(tet("m", [0.6, 3.6, 1.8], triangles=np.zeros((10 ** 6, 3), dtype=int)))],
                                [SceneCode.MALFORMED_MESH]),
        "overlaps the platform": ([Op.add(box("x", p, size=0.1))], [SceneCode.OVERLAPS_PLATFORM]),
        "overlaps a cable": ([Op.add(box("x", [1.0, 0.2, 1.6], size=0.3))], [SceneCode.OVERLAPS_CABLE]),
        "move onto the platform": ([Op.move("box_01", [*p, *ID])], [SceneCode.OVERLAPS_PLATFORM]),
        "unknown operation": ([Op(9, obstacle=box("x", [0.6, 3.6, 1.8]))], [SceneCode.UNKNOWN_OPERATION]),
        "operation 0": ([Op(0, id="box_01")], [SceneCode.UNKNOWN_OPERATION]),
        "empty id": ([Op.add(box("", [0.6, 3.6, 1.8]))], [SceneCode.UNKNOWN_OPERATION]),
        "good + bad": ([Op.remove("box_01"), Op.add(box("x", [0.6, 3.6, 1.8], size=0.0))],
                       [SceneCode.NOT_APPLIED, SceneCode.MALFORMED_SHAPE]),
    }


@pytest.mark.parametrize("case", list(_cases(np.zeros(7))))
def test_every_refusal_has_its_code_and_leaves_the_scene_unchanged(live, case):
    ops, expected = _cases(live.scene.start)[case]
    before = _state(live)
    r = live.apply(ops, platform_pose=live.scene.start)
    assert not r.applied and list(r.codes) == [int(c) for c in expected], r.messages
    assert r.version == 1 and _state(live) == before
    assert all(m for m in r.messages) and not r.changed and not r.removed
    refused = [m for c, m in zip(r.codes, r.messages) if c != SceneCode.NOT_APPLIED]
    assert all(m.startswith("operations[") for m in refused)


def test_overlap_codes_follow_the_scene_collision_rule(live):
    """The cable case really crosses a cable at the start pose and not the platform."""
    start = live.scene.start
    probe = live.scene.replace_obstacles([]).with_obstacles([box("x", [1.0, 0.2, 1.6], size=0.3)])
    labels = {h.label for h in probe.collisions(start)}
    assert labels and all(lab.startswith("cable_") and lab.endswith("/x") for lab in labels)
    # without a platform pose nothing is checked for overlap
    assert live.apply([Op.add(box("x", [1.0, 0.2, 1.6], size=0.3))]).applied


def test_internal_errors_refuse_the_request(live, monkeypatch):
    before = _state(live)

    def boom(*_a, **_k):
        raise RuntimeError("injected")
    monkeypatch.setattr(Scene, "collisions", boom)
    r = live.apply([Op.add(box("x", [0.6, 3.6, 1.8]))], platform_pose=live.scene.start)
    assert r.codes == (int(SceneCode.INTERNAL_ERROR),) and "injected" in r.messages[0]
    assert _state(live) == before


def test_a_conversion_error_carried_by_the_operation_gets_its_code(live):
    from cdpr_model.errors import ConfigError
    from cdpr_model.meshes import MeshError
    r = live.apply([Op(SceneOp.ADD, id="m", error=MeshError("too big")), Op(SceneOp.ADD, id="s", error=ConfigError("x"))])
    assert r.codes == (int(SceneCode.MALFORMED_MESH), int(SceneCode.MALFORMED_SHAPE))


def test_moved_mesh_keeps_its_parts_and_adopt_rebuilds_the_same_scene(live):
    start = live.scene.start
    assert live.apply([Op.add(tet("m", [0.6, 3.6, 1.8]))], platform_pose=start).applied
    mesh_ob = live.scene.obstacle("m")
    parts = mesh_ob.mesh.parts
    assert live.apply([Op.move("m", [0.7, 3.6, 1.8, *ID])], platform_pose=start).applied
    moved = live.scene.obstacle("m")
    assert moved.mesh is mesh_ob.mesh and moved.mesh.parts is parts
    # a subscriber rebuilds the owner's scene from its obstacles and version
    sub = VersionedScene(Scene.load("icra2021", RobotModel.default()))
    copies = [o.with_pose(o.pose) for o in live.scene.obstacles]             # equal content, new objects
    changed = sub.adopt(copies, live.version)
    assert sub.version == live.version == 3
    assert [o.id for o in sub.scene.obstacles] == [o.id for o in live.scene.obstacles]
    assert changed == ("m",)                                                  # only the added mesh is new
    kept = sub.scene.obstacle("box_01")
    assert kept is sub.initial.obstacle("box_01")                              # equal obstacles keep their bodies
    poses = np.array([[1.8, y, 0.9, *ID] for y in np.linspace(0.5, 3.5, 40)])
    np.testing.assert_array_equal(sub.scene.state_valid(poses), live.scene.state_valid(poses))
    assert same_obstacle(moved, copies[-1]) and not same_obstacle(moved, mesh_ob)
