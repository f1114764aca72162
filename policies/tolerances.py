"""How close is close enough: the tolerances of the completion checks (:mod:`policies.checks`).

The defaults are calibrated to the scripted expert, which converges to ~2 mm; they leave margin without
passing sloppy poses. The oracle verifier takes its own from config (``verifier.tolerances``) so they can be
calibrated for the actor actually used (a learned actor's steady offsets are larger); the expert's stage
tracking always uses the defaults.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Tolerances:
    """Distances in metres, angles in radians, speeds in m/s (fingers: rad/s)."""

    xy: float = 0.012  #: pinch to hover pose, horizontally (approach)
    z: float = 0.015  #: pinch to hover pose, vertically (approach), and to retreat height
    yaw: float = 0.15  #: hand to grasp orientation (descend)
    hover_yaw: float = 0.3  #: hand to grasp orientation at the hover pose (approach)
    fine_xy: float = 0.008  #: pinch to grasp pose (descend); object over its target (carry, lower)
    fine_z: float = 0.008  #: pinch to grasp height (descend); object at its resting height (lower)
    rest_speed: float = 0.05  #: an object slower than this rests (release, place)
    settled_fingers: float = 0.6  #: fingers slower than this have stopped closing (grasp)


#: The expert's own (and the oracle's unless configured).
DEFAULT = Tolerances()
