"""The privileged state snapshot an env adapter hands to oracle components (plain numpy, no MuJoCo)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Shape:
    """A collision shape in the arena frame, for clearance checks: a ``"capsule"`` (``size``: radius and
    half length along ``rot``'s z axis; a sphere when the half length is 0) or a ``"box"`` (``size``: half
    extents along ``rot``'s axes)."""

    kind: str
    pos: np.ndarray
    rot: np.ndarray
    size: np.ndarray


@dataclass(frozen=True)
class Body:
    """An object's pose: ``pos`` is the centre of its bounding box, ``half`` the world-axis half extents."""

    pos: np.ndarray
    quat: np.ndarray
    half: np.ndarray
    vel: np.ndarray
    yaw: float = 0.0
    #: Yaw period of the grasp axis: pi for a brick (two faces to pinch), pi/2 for a square box.
    grasp_period: float = np.pi
    #: Half width across the grasp axis (what the fingers close on).
    grasp_half: float = 0.02
    #: Half length along the other horizontal axis (the long side of a brick).
    long_half: float = 0.02
    fixed: bool = False
    #: Footprint radius for round objects (a pedestal's column); 0 means the box ``half`` is the footprint.
    radius: float = 0.0
    #: Half height in the object's own frame (``half`` is the world-axis box, which grows when it tilts).
    local_half_z: float = 0.0
    #: Collision shapes the hand can touch, where the bounding box is too coarse (a pedestal's column and
    #: cradle); empty means the box ``pos`` ± ``half``.
    parts: tuple[Shape, ...] = ()

    @property
    def level(self) -> bool:
        """Whether the object stands upright within 1.5 degrees."""
        _, x, y, _ = self.quat
        return bool(1.0 - 2.0 * (x * x + y * y) >= np.cos(np.radians(1.5)))

    @property
    def bottom(self) -> float:
        """Height of the lowest point."""
        return float(self.pos[2] - self.half[2])

    @property
    def top(self) -> float:
        """Height of the highest point."""
        return float(self.pos[2] + self.half[2])

    def gap(self, point: np.ndarray) -> float:
        """Horizontal distance from ``point`` (x, y) to the object's footprint (0 inside it)."""
        offset = np.asarray(point, dtype=float)[:2] - self.pos[:2]
        if self.radius > 0:
            return max(float(np.linalg.norm(offset)) - self.radius, 0.0)
        return float(np.linalg.norm(np.maximum(np.abs(offset) - self.half[:2], 0.0)))


@dataclass(frozen=True)
class Region:
    """An axis-aligned box in the arena: a goal zone, a bin's inside, a remembered place."""

    center: np.ndarray
    half: np.ndarray
    kind: str = "region"
    #: Height an object placed in the region rests on (the floor, a bin's bottom); default: the box bottom.
    support: float | None = None

    def contains(self, point: np.ndarray) -> bool:
        """Whether ``point`` lies inside the box."""
        return bool(np.all(np.abs(np.asarray(point) - self.center) <= self.half))

    @property
    def floor(self) -> float:
        """Height an object placed here rests on."""
        return float(self.center[2] - self.half[2]) if self.support is None else float(self.support)


@dataclass(frozen=True)
class WorldState:
    """Privileged simulator state at one instant, for scripted experts and oracle verifiers.

    ``held`` names the object the fingers grip from both sides (``None`` when nothing is held);
    ``initial`` keeps every object's pose at the start of the episode (what memory tasks ask for);
    ``aliases`` resolves memory names (``cued_zone`` → ``red_zone``); ``latched`` records predicates that
    became true at some step (``visited``).
    """

    step: int
    episode: int
    task: str
    objects: Mapping[str, Body]
    regions: Mapping[str, Region]
    pinch_pos: np.ndarray
    pinch_rmat: np.ndarray
    arm_qpos: np.ndarray
    arm_qvel: np.ndarray
    finger_qpos: np.ndarray
    finger_qvel: np.ndarray
    held: str | None
    touching: Mapping[str, int] = field(default_factory=dict)
    initial: Mapping[str, Body] = field(default_factory=dict)
    aliases: Mapping[str, str] = field(default_factory=dict)
    latched: frozenset[tuple[str, str, str]] = frozenset()

    @property
    def closure(self) -> float:
        """Mean finger closure: 0 fully open, 1 fully closed."""
        return float(np.mean((self.finger_qpos - 0.15) / 1.2))

    @property
    def pinch_yaw(self) -> float:
        """Yaw of the pinch site's closing axis (its x axis) in the arena frame."""
        return float(np.arctan2(self.pinch_rmat[1, 0], self.pinch_rmat[0, 0]))

    def resolve(self, name: str) -> str:
        """Follow a memory alias (``cued_zone``) to the name it stands for this episode."""
        return self.aliases.get(name, name)

    def place_of(self, name: str) -> Body | Region:
        """The object or region called ``name`` (aliases resolved)."""
        name = self.resolve(name)
        region = self.regions.get(name)
        if region is not None and (region.kind == "container" or name not in self.objects):
            return region
        return self.objects[name]
