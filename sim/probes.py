"""Ultrasound probes as PyBullet collision shapes.

Each probe is described in its own frame (DESIGN.md §2): the origin is the centre of the
transducer face (the *tip*), ``z`` points out of the face into the body, ``x`` runs along the
array, ``y`` across it. The wrist force/torque sensor sits ``sensor_offset_m`` behind the tip on
the axis, at ``(0, 0, -sensor_offset_m)``.

* ``linear``: the paper's L12-5N40-M3 class, a flat 40 mm x 10 mm face.
* ``convex``: the paper's MC10-5R10S-3 class, a micro-convex tip whose face is a cylinder of
  radius 10 mm curved along the array (in the imaging plane), 10 mm across.
"""

from __future__ import annotations

import math

import numpy as np
from dataclasses import dataclass

from sim.checks import integer, real
from sim.errors import ProbeError

PROBES = ("linear", "convex")


@dataclass(frozen=True)
class ProbeGeometry:
    """Geometry and mass of a probe.

    Attributes:
        name: ``"linear"`` or ``"convex"``.
        face_length_m: extent of the face along the array (probe ``x``), metres.
        face_width_m: extent of the face across the array (probe ``y``), metres.
        tip_radius_m: radius of curvature of the face in the imaging plane; ``None`` for flat.
        body_height_m: height of the housing above the face (collision only at the face end).
        sensor_offset_m: distance from the tip back along the axis to the wrist sensor.
        mass_kg: probe mass (carried by the sensor; its weight is compensated in the reading).
    """

    name: str
    face_length_m: float
    face_width_m: float
    tip_radius_m: float | None
    body_height_m: float = 0.06
    sensor_offset_m: float = 0.10
    mass_kg: float = 0.2
    arc_segments: int = 128  # 1.4-deg facets; 16 made the centre of pressure an 11-deg staircase

    def __post_init__(self) -> None:
        # A NaN length failed in the ray cast (RTreeError), arc_segments=0 divided by zero and a
        # 1 m face rested on the phantom's edge in silence: each in a range, by name.
        for name, hi in (("face_length_m", 0.1), ("face_width_m", 0.05), ("body_height_m", 0.5), ("sensor_offset_m", 0.5)):
            real(name, getattr(self, name), 0.0, hi, lo_open=True, error=ProbeError, unit=" m")
        if self.tip_radius_m is not None:
            real("tip_radius_m", self.tip_radius_m, 0.002, 1.0, error=ProbeError, unit=" m")
        real("mass_kg", self.mass_kg, 0.0, 5.0, lo_open=True, error=ProbeError, unit=" kg")
        integer("arc_segments", self.arc_segments, 4, 4096, error=ProbeError)

    @property
    def is_convex(self) -> bool:
        return self.tip_radius_m is not None

    @property
    def reach_m(self) -> float:
        """Half the face's diagonal, metres: how far from the axis the face's corners lie."""
        return math.hypot(self.face_length_m / 2, self.face_width_m / 2)

    @property
    def footprint_half_m(self) -> tuple[float, float]:
        """Half extents of the probe's cross-section across its axis (probe ``x``, ``y``), metres:
        the prism it sweeps along the axis (the convex tip's housing is as wide as its arc)."""
        return max(self.face_length_m, 2.0 * (self.tip_radius_m or 0.0)) / 2, self.face_width_m / 2

    def face_samples(self, n_x: int = 9, n_y: int = 5) -> np.ndarray:
        """``n x 3`` points on the probe's contact surface in the probe (tip) frame, metres.

        Used to find how far the probe may travel along its axis before touching (ray casts); the
        flat face is sampled on a grid with its edges, the convex tip along its arc.
        """
        ys = np.linspace(-self.face_width_m / 2, self.face_width_m / 2, n_y)
        if not self.is_convex:
            xs = np.linspace(-self.face_length_m / 2, self.face_length_m / 2, n_x)
            return np.array([(x, y, 0.0) for x in xs for y in ys])
        r = float(self.tip_radius_m)
        angles = np.linspace(-math.pi / 2, math.pi / 2, 4 * n_x + 1)
        return np.array([(r * math.sin(a), y, r * (math.cos(a) - 1.0)) for a in angles for y in ys])

    def collision_shapes(self) -> list[dict]:
        """PyBullet collision primitives in the *sensor* frame (origin at the wrist).

        Returns:
            A list of dicts with ``type`` (``"box"`` with ``half_extents``, or ``"hull"`` with
            ``vertices``, metres), ``position`` and ``orientation`` (quaternion ``x, y, z, w``).
        """
        L = self.sensor_offset_m
        if not self.is_convex:  # flat linear face
            h = self.body_height_m
            # A box whose bottom face is the transducer face, centred on the axis at the tip.
            return [
                {
                    "type": "box",
                    "half_extents": (self.face_length_m / 2, self.face_width_m / 2, h / 2),
                    "position": (0.0, 0.0, L - h / 2),
                    "orientation": (0.0, 0.0, 0.0, 1.0),
                }
            ]
        r = float(self.tip_radius_m)
        h = self.body_height_m
        # One convex hull: a half cylinder of radius r curved in the imaging plane (x-z), axis along
        # probe y, lowest line at the tip, under a housing of width 2r. Bullet's polyhedral contact
        # on a hull is steadier than its implicit cylinder, which rocks and fails to settle.
        half_w = self.face_width_m / 2
        centre_z = L - r
        verts = []
        for k in range(self.arc_segments + 1):
            a = -math.pi / 2 + math.pi * k / self.arc_segments
            x, z = r * math.sin(a), centre_z + r * math.cos(a)
            verts += [(x, -half_w, z), (x, half_w, z)]
        top = L - h
        verts += [(-r, -half_w, top), (-r, half_w, top), (r, -half_w, top), (r, half_w, top)]
        return [{"type": "hull", "vertices": verts, "position": (0.0, 0.0, 0.0), "orientation": (0.0, 0.0, 0.0, 1.0)}]


LINEAR = ProbeGeometry(name="linear", face_length_m=0.040, face_width_m=0.010, tip_radius_m=None)
CONVEX = ProbeGeometry(name="convex", face_length_m=0.020, face_width_m=0.010, tip_radius_m=0.010)


def get_probe(name: str) -> ProbeGeometry:
    """The probe called ``name`` (one of :data:`PROBES`)."""
    if name == "linear":
        return LINEAR
    if name == "convex":
        return CONVEX
    raise ProbeError(f"unknown probe {name!r}; allowed: {', '.join(PROBES)}")
