"""Read privileged state from physics: object bounding boxes, finger contacts, the held object.

:class:`Snapshotter` precomputes ids and body-frame bounding boxes once per compiled model, then turns a
physics instant into :class:`~envs.world.Body` values and the name of the held object.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import mujoco
import numpy as np

from envs.binding import ObjectRef
from envs.world import Body, Shape

#: Finger geoms by side of the pinch: finger 1 faces fingers 2 and 3 across the pinch site's x axis.
_SIDE_A = ("finger_knuckle_1", "finger_tip_1")
_SIDE_B = ("finger_knuckle_2", "finger_tip_2", "finger_knuckle_3", "finger_tip_3")
#: Touch bits: side A, side B, palm.
TOUCH_A, TOUCH_B, TOUCH_PALM = 1, 2, 4


class Snapshotter:
    """Fast reads of object poses and contacts for one compiled model."""

    def __init__(self, physics: Any, objects: Sequence[ObjectRef], hand: Any) -> None:
        model = physics.model
        self.objects = tuple(objects)
        self.body_ids = np.array([physics.bind(o.body).element_id for o in objects], dtype=int)
        self.owner = np.full(model.ngeom, -1, dtype=int)
        self.local_center = np.zeros((len(objects), 3))
        self.local_half = np.zeros((len(objects), 3))
        for i, obj in enumerate(objects):
            ids = np.atleast_1d(physics.bind(list(obj.geoms)).element_id)
            self.owner[ids] = i
            self.local_center[i], self.local_half[i] = local_box(physics, ids, self.body_ids[i])
        self.side = np.zeros(model.ngeom, dtype=int)
        hand_bits = [0, 0]
        for geom in hand.mjcf_model.find_all("geom"):
            gid = physics.bind(geom).element_id
            name = geom.name or ""
            self.side[gid] = TOUCH_A if name in _SIDE_A else TOUCH_B if name in _SIDE_B else TOUCH_PALM
            hand_bits[0] |= int(model.geom_contype[gid])
            hand_bits[1] |= int(model.geom_conaffinity[gid])
        # Round objects (a pedestal) are described by their shapes: the bounding box hides the column's taper
        # and the cradle on top.
        self.part_geoms = [_hand_colliders(model, physics.bind(list(o.geoms)).element_id, hand_bits) if o.round else () for o in objects]

    def bodies(self, physics: Any) -> dict[str, Body]:
        """Every object's pose, world-axis bounding box and grasp axis now."""
        data = physics.data
        out = {}
        for i, obj in enumerate(self.objects):
            bid = self.body_ids[i]
            rot = data.xmat[bid].reshape(3, 3)
            pos = data.xpos[bid] + rot @ self.local_center[i]
            half = np.abs(rot) @ self.local_half[i]
            axis = rot[:, obj.short_axis]
            vel = np.zeros(6)
            mujoco.mj_objectVelocity(physics.model.ptr, data.ptr, mujoco.mjtObj.mjOBJ_BODY, bid, vel, 0)
            out[obj.name] = Body(
                pos=pos,
                quat=np.array(data.xquat[bid]),
                half=half,
                vel=vel[3:].copy(),
                yaw=float(np.arctan2(axis[1], axis[0])),
                grasp_period=obj.grasp_period,
                grasp_half=float(self.local_half[i][obj.short_axis]),
                long_half=float(self.local_half[i][1 - obj.short_axis]),
                fixed=obj.fixed,
                radius=float(max(self.local_half[i][:2])) if obj.round else 0.0,
                local_half_z=float(self.local_half[i][2]),
                parts=tuple(_shape(physics, gid) for gid in self.part_geoms[i]),
            )
        return out

    def touching(self, physics: Any) -> np.ndarray:
        """Per object, the bitwise-or of hand parts in contact with it (``TOUCH_A | TOUCH_B`` = pinched)."""
        contact = physics.data.ptr.contact
        touch = np.zeros(len(self.objects), dtype=int)
        g1, g2 = np.asarray(contact.geom1), np.asarray(contact.geom2)
        for a, b in ((g1, g2), (g2, g1)):
            mask = (self.owner[a] >= 0) & (self.side[b] > 0)
            np.bitwise_or.at(touch, self.owner[a][mask], self.side[b][mask])
        return touch

    def held(self, physics: Any, touch: np.ndarray) -> str | None:
        """The object pinched from both sides, if any (the highest one when the fingers reach two)."""
        pinched = np.flatnonzero((touch & (TOUCH_A | TOUCH_B)) == (TOUCH_A | TOUCH_B))
        if not len(pinched):
            return None
        heights = physics.data.xpos[self.body_ids[pinched], 2]
        return self.objects[int(pinched[int(np.argmax(heights))])].name


def _hand_colliders(model: Any, geom_ids: Any, hand_bits: Sequence[int]) -> tuple[int, ...]:
    """The geoms among ``geom_ids`` that collide with the hand (MuJoCo's contype/conaffinity rule)."""
    ids = np.atleast_1d(geom_ids)
    hit = (model.geom_contype[ids] & hand_bits[1]) | (model.geom_conaffinity[ids] & hand_bits[0])
    return tuple(int(g) for g in ids[hit > 0])


def _shape(physics: Any, gid: int) -> Shape:
    """A geom as a capsule (spheres, capsules) or a box (boxes; anything else by its bounding box)."""
    model, data = physics.model.ptr, physics.data.ptr
    rot = np.array(data.geom_xmat[gid]).reshape(3, 3)
    pos, size, kind = np.array(data.geom_xpos[gid]), model.geom_size[gid], model.geom_type[gid]
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        return Shape("capsule", pos, rot, np.array([size[0], 0.0]))
    if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
        return Shape("capsule", pos, rot, np.array([size[0], size[1]]))
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        return Shape("box", pos, rot, np.array(size[:3]))
    center, half = model.geom_aabb[gid, :3], model.geom_aabb[gid, 3:]
    return Shape("box", pos + rot @ center, rot, np.array(half))


def local_box(physics: Any, geom_ids: np.ndarray, body_id: int) -> tuple[np.ndarray, np.ndarray]:
    """Bounding box of the collision geoms ``geom_ids`` in the frame of ``body_id``, at the current pose
    (geoms of rigidly attached child bodies included)."""
    model, data = physics.model.ptr, physics.data.ptr
    signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
    body_rot, body_pos = data.xmat[body_id].reshape(3, 3), data.xpos[body_id]
    corners = []
    for gid in geom_ids:
        if model.geom_contype[gid] == 0 and model.geom_conaffinity[gid] == 0:
            continue
        center, half = model.geom_aabb[gid, :3], model.geom_aabb[gid, 3:]
        rot = data.geom_xmat[gid].reshape(3, 3)
        world = (center + signs * half) @ rot.T + data.geom_xpos[gid]
        corners.append((world - body_pos) @ body_rot)
    if not corners:
        return np.zeros(3), np.full(3, 0.01)
    pts = np.vstack(corners)
    lo, hi = pts.min(0), pts.max(0)
    return (lo + hi) / 2, (hi - lo) / 2
