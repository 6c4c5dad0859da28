"""Scene specs for the benches: a config/scenarios name, or a seeded generator ``name:seed``.

``load_scene("icra2021", robot)``, ``load_scene("shelf", robot)``, ``load_scene("clutter:7", robot)``
(:mod:`cdpr_model.scene_generators`; ``clutter:7`` = the 12-box clutter scene of seed 7).
A spec is a plain string so it can travel to a worker process (local or Ray).
"""
from __future__ import annotations

from typing import Any


def load_scene(spec: str, robot: Any):
    from cdpr_model.scene import Scene
    from cdpr_model.scene_generators import GENERATORS, generate
    name, _, seed = str(spec).partition(":")
    if seed or (name in GENERATORS and name not in Scene.available()):
        return Scene.from_dict(generate(name, int(seed or 1), robot), robot, source=f"<generated {spec}>")
    return Scene.load(name, robot)


def family(spec: str) -> str:
    """The scene family of a spec (``clutter:7`` -> ``clutter``)."""
    return str(spec).partition(":")[0]
