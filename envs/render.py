"""Observation settings, cameras and render quality for the manipulation world (edits MJCF before compiling)."""

from __future__ import annotations

from collections.abc import Iterable

from dm_control.manipulation.shared import cameras as dm_cameras
from dm_control.manipulation.shared import observations

from envs.registration import CAMERA_NAMES

#: dm_control manipulation's placement of each camera ``env.cameras`` may name (every task has ``front_close``).
CAMERAS = {name: getattr(dm_cameras, name.upper()) for name in CAMERA_NAMES}

#: What "fast" rendering changes: one 84x84 frame drops from ~130 ms to ~10 ms on CPU (notes/dm_control.md).
QUALITIES = ("fast", "default")


def observation_settings(prop_features: bool = True) -> observations.ObservationSettings:
    """Feature observables; cameras stay disabled because the adapter renders them on demand."""
    features = observations.PERFECT_FEATURES
    if not prop_features:
        features = features._replace(prop_pose=observations.VISION.prop_pose)
    return features


def add_cameras(mjcf_root, names: Iterable[str]) -> None:
    """Add each named camera (one of :data:`CAMERAS`) the model lacks to its worldbody, as dm_control places it."""
    have = {c.name for c in mjcf_root.worldbody.get_children("camera")}
    for name in names:
        if name not in have:
            mjcf_root.worldbody.add("camera", **CAMERAS[name]._asdict())


def apply_render_quality(mjcf_root, quality: str, image_size: int) -> None:
    """Set shadows, reflectance and offscreen buffer on ``mjcf_root`` for the chosen ``quality``."""
    if quality not in QUALITIES:
        raise ValueError(f"render_quality must be one of {QUALITIES}, got {quality!r}")
    glob = mjcf_root.visual.get_children("global")
    glob.offwidth = max(int(image_size), 64)
    glob.offheight = max(int(image_size), 64)
    if quality == "default":
        return
    mjcf_root.visual.quality.shadowsize = 0
    mjcf_root.visual.quality.offsamples = 0
    for light in mjcf_root.find_all("light"):
        light.castshadow = "false"
    for material in mjcf_root.find_all("material"):
        if material.reflectance:
            material.reflectance = 0.0
