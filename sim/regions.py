"""Scanning regions on a supine body, placed by the body's own skeleton and skin.

A region is a rule, not a coordinate: it names a point of the anterior skin by fractions of
distances between anny's skeleton joints (:data:`sim.bodies.LANDMARK_BONES`), then finds the skin
there by a vertical ray cast onto the body's mesh. The same rule lands on the same anatomy when the
phenotype changes the body's size and shape (a test moves every region across H0, H1, H2 and a
tall and a short body and checks that it stays on the torso's front, in its quadrant).

Landmarks (world frame of :mod:`sim.bodies`: ``x`` towards the head, ``y`` towards the patient's
right, ``z`` up from the table):

* ``hips``: the midpoint of the hip joints (femoral heads, ``upperleg01.L/R``), about the level
  of the pubic symphysis; ``x = 0`` by construction.
* ``navel``: the ``spine03`` joint (lower lumbar spine), about the level of the umbilicus.
* ``half_pelvis``: half the distance between the hip joints.
* ``costal``: 30 % of the way from ``spine02`` (thoracolumbar junction) to ``spine01`` (chest),
  the level of the lower costal margin.
* ``half_shoulders``: half the distance between the shoulder joints (``shoulder01.L/R``).

Regions:

* ``suprapubic`` (alias ``bladder``): on the midline, a quarter of the way from ``hips`` to
  ``navel``: the transabdominal bladder window, a few centimetres above the symphysis.
* ``left-lower-quadrant`` / ``right-lower-quadrant`` (``llq`` / ``rlq``): halfway from ``hips``
  to ``navel``, 0.6 ``half_pelvis`` to the patient's left / right (near McBurney's point on the
  right).
* ``ribs``: at the ``costal`` level, half of ``half_shoulders`` to the patient's right, on the
  mid-clavicular line: over the lower right ribs (the intercostal liver window).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.errors import BodyError, SceneError
from sim.ground_truth import topmost_hit

#: Region names, canonical first.
REGIONS: tuple[str, ...] = ("suprapubic", "left-lower-quadrant", "right-lower-quadrant", "ribs")
#: Short names accepted on the command line.
REGION_ALIASES: dict[str, str] = {"bladder": "suprapubic", "llq": "left-lower-quadrant", "rlq": "right-lower-quadrant"}
#: Steepest skin the nominal (vertical) probe may be asked to scan: the angle between the skin's
#: outward normal and world ``+z``, degrees.
MAX_SKIN_TILT_DEG = 60.0


@dataclass(frozen=True)
class Region:
    """A scanning region placed on one body.

    Attributes:
        name: canonical region name (:data:`REGIONS`).
        description: what it scans.
        point_m: ``(3,)`` the contact point on the skin, world frame, metres.
        target_xy_m: ``(2,)`` where the region's rule put it before the ray cast.
    """

    name: str
    description: str
    point_m: np.ndarray
    target_xy_m: np.ndarray


_DESCRIPTIONS = {
    "suprapubic": "midline, a quarter of the way from the pubic level to the navel (bladder window)",
    "left-lower-quadrant": "halfway from the pubic level to the navel, to the patient's left",
    "right-lower-quadrant": "halfway from the pubic level to the navel, to the patient's right",
    "ribs": "lower costal margin on the right mid-clavicular line (intercostal liver window)",
}


def canonical_region(name: str) -> str:
    """The canonical name of a region or alias.

    Raises:
        BodyError: an unknown region.
    """
    key = REGION_ALIASES.get(name, name)
    if key not in REGIONS:
        allowed = ", ".join(list(REGIONS) + sorted(REGION_ALIASES))
        raise BodyError(f"unknown region {name!r}; allowed: {allowed}")
    return key


def region_target_xy(body, name: str) -> np.ndarray:
    """``(2,)`` world ``(x, y)`` of a region by its landmark rule (before the ray cast), metres.

    Args:
        body: a :class:`sim.bodies.Body`.
        name: a region name or alias.
    """
    key = canonical_region(name)
    lm = body.landmarks_m
    hips = 0.5 * (lm["upperleg01.L"] + lm["upperleg01.R"])
    navel = lm["spine03"]
    half_pelvis = 0.5 * abs(lm["upperleg01.R"][1] - lm["upperleg01.L"][1])
    half_shoulders = 0.5 * abs(lm["shoulder01.R"][1] - lm["shoulder01.L"][1])
    # +y is the patient's right (sim.bodies: the left is at -y).
    if key == "suprapubic":
        return np.array([hips[0] + 0.25 * (navel[0] - hips[0]), 0.0])
    if key in ("left-lower-quadrant", "right-lower-quadrant"):
        side = -1.0 if key == "left-lower-quadrant" else 1.0
        return np.array([hips[0] + 0.5 * (navel[0] - hips[0]), side * 0.6 * half_pelvis])
    costal = lm["spine02"][0] + 0.3 * (lm["spine01"][0] - lm["spine02"][0])
    return np.array([costal, 0.5 * half_shoulders])


def place_region(body, name: str, intersector=None) -> Region:
    """Place a region on a body's skin: its rule's ``(x, y)``, then a vertical ray onto the mesh.

    Args:
        body: a :class:`sim.bodies.Body`.
        name: a region name or alias.
        intersector: a prebuilt trimesh ray intersector on ``body.mesh`` (reused).

    Raises:
        BodyError: unknown region, or the rule's point is not on the body's front.
    """
    key = canonical_region(name)
    xy = region_target_xy(body, key)
    if intersector is None:
        intersector = getattr(body, "ray_engine", None)
    return Region(key, _DESCRIPTIONS[key], skin_point_below(body.mesh, xy, intersector, what=f"region {key!r}"), xy)


def skin_tilt_deg(normal: np.ndarray) -> float:
    """How far skin with outward unit ``normal`` is from horizontal, degrees (its normal from +z)."""
    return float(np.degrees(np.arccos(np.clip(normal[2], -1.0, 1.0))))


def skin_point_below(mesh, xy_m: np.ndarray, intersector=None, what: str = "point") -> np.ndarray:
    """The topmost skin point of ``mesh`` at world ``(x, y)``, facing up (a vertical ray cast).

    Raises:
        BodyError: no skin there, or the skin there faces sideways or down (steeper than
            :data:`MAX_SKIN_TILT_DEG`).
    """
    try:
        hit, normal, _ = topmost_hit(mesh, xy_m, intersector)
    except SceneError:
        raise BodyError(f"{what} at x={xy_m[0]:.3f} y={xy_m[1]:.3f} m is off the body (a vertical ray misses it)") from None
    tilt = skin_tilt_deg(normal)
    if tilt > MAX_SKIN_TILT_DEG:
        raise BodyError(f"{what} at x={xy_m[0]:.3f} y={xy_m[1]:.3f} m: the skin there is {tilt:.0f} deg from horizontal; allowed: up to {MAX_SKIN_TILT_DEG:.0f}")
    return hit
