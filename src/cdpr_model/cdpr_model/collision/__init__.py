"""Collision checking of a CDPR among obstacles (paper §IV-B, Fig. 4): numpy broad phase, GJK
(python-fcl) narrow phase. ROS-free; :class:`cdpr_model.scene.Scene` is the public facade.

* :mod:`.model` — :class:`CollisionModel`: the bodies as arrays, thresholds, FCL objects and
  the pair geometry every check shares;
* :mod:`.state` — is a pose free (batched, and a single-pose fast path pinned to it);
* :mod:`.motion` — is a whole lerp/slerp motion free (batched, and a single-motion fast path
  pinned to it; one cable/cable motion check);
* :mod:`.distance` — colliding pairs and exact clearances per pair class.
"""
from .distance import OVERLAP, Clearance, Collision
from .model import CollisionModel

__all__ = ["OVERLAP", "Clearance", "Collision", "CollisionModel"]
