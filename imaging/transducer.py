"""The transducer array of a probe: its scan lines in the probe frame, depth and frequency.

The probe frame is sim's (DESIGN.md §2): origin at the centre of the face (the tip), ``z`` along
the probe axis into the body, ``x`` along the array, ``y`` across it.

* **linear** (the paper's L12-5N40 class): ``n_lines`` parallel lines along ``z`` from elements
  spread evenly over the 40 mm face.
* **convex** (MC10-5R10S class): a fan of ``n_lines`` radial lines from elements on the tip's arc
  of radius 10 mm, spanning :attr:`Transducer.fan_deg` in the imaging plane.

Each element is sampled at :attr:`Transducer.elevation_samples` points across the face (probe
``y``) for the acoustic-contact test (:mod:`imaging.contact`).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np

from imaging.errors import ImagingConfigError
from sim.probes import ProbeGeometry

#: Default imaging settings by probe name: (depth m, centre frequency MHz, fan deg or None).
DEFAULTS = {"linear": (0.060, 7.5, None), "convex": (0.080, 6.5, 100.0)}
MAX_LINES = 1024
MAX_SAMPLES = 4096
#: Most contact points per element, and slice sub-planes.
MAX_SUBSAMPLES = 64


def _is_int(value) -> bool:
    return isinstance(value, (numbers.Integral, np.integer)) and not isinstance(value, bool)


def _is_real(value) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


@dataclass(frozen=True)
class Transducer:
    """Scan-line geometry and acquisition settings of a probe.

    Attributes:
        probe: the probe's geometry (sim).
        n_lines: scan lines (image columns), ``>= 1``.
        n_samples: samples per line (image rows), ``>= 2``.
        depth_m: imaging depth along each line from its element, metres.
        frequency_mhz: centre frequency, MHz (attenuation and the point-spread size follow it).
        fan_deg: convex probes: angular span of the fan in the imaging plane, degrees.
        elevation_samples: points across the face per element for the contact test.
        slice_thickness_m: elevation thickness of the beam (the slice), metres.
        slice_planes: sub-planes across the slice over which echo power is averaged (partial
            volume: a bone the slice only grazes casts a partial shadow), ``>= 1``, weighted
            by a Gaussian elevation profile whose FWHM is the slice thickness.
    """

    probe: ProbeGeometry
    n_lines: int = 128
    n_samples: int = 256
    depth_m: float = 0.060
    frequency_mhz: float = 7.5
    fan_deg: float | None = None
    elevation_samples: int = 9
    slice_thickness_m: float = 2.0e-3
    slice_planes: int = 5

    def __post_init__(self) -> None:
        if not isinstance(self.probe, ProbeGeometry):
            raise ImagingConfigError(f"a transducer needs a sim.probes.ProbeGeometry, got {type(self.probe).__name__}")
        if not (_is_int(self.n_lines) and 1 <= self.n_lines <= MAX_LINES):
            raise ImagingConfigError(f"the number of scan lines must be an integer in [1, {MAX_LINES}], got {self.n_lines!r}")
        if not (_is_int(self.n_samples) and 2 <= self.n_samples <= MAX_SAMPLES):
            raise ImagingConfigError(f"the number of samples per line must be an integer in [2, {MAX_SAMPLES}], got {self.n_samples!r}")
        for name in ("elevation_samples", "slice_planes"):
            if not (_is_int(getattr(self, name)) and 1 <= getattr(self, name) <= MAX_SUBSAMPLES):
                raise ImagingConfigError(f"{name} must be an integer in [1, {MAX_SUBSAMPLES}], got {getattr(self, name)!r}")
        for name in ("depth_m", "frequency_mhz", "slice_thickness_m") + (("fan_deg",) if self.fan_deg is not None else ()):
            if not _is_real(getattr(self, name)):
                raise ImagingConfigError(f"{name} must be a real number, got {type(getattr(self, name)).__name__} {getattr(self, name)!r}")
        if not (math.isfinite(self.depth_m) and 0.005 <= self.depth_m <= 0.3):
            raise ImagingConfigError(f"imaging depth must be within [5, 300] mm, got {self.depth_m * 1e3:g} mm")
        if not (math.isfinite(self.frequency_mhz) and 0.5 <= self.frequency_mhz <= 30.0):
            raise ImagingConfigError(f"frequency must be within [0.5, 30] MHz, got {self.frequency_mhz:g}")
        if self.probe.is_convex:
            if self.fan_deg is None or not (math.isfinite(self.fan_deg) and 1.0 <= self.fan_deg <= 180.0):
                raise ImagingConfigError(f"a convex probe needs a fan angle within [1, 180] deg, got {self.fan_deg}")
        if self.elevation_samples < 1:
            raise ImagingConfigError(f"elevation samples must be >= 1, got {self.elevation_samples}")
        if self.slice_planes < 1 or not (math.isfinite(self.slice_thickness_m) and 0 <= self.slice_thickness_m <= 0.01):
            raise ImagingConfigError(f"slice planes must be >= 1 and the slice thickness within [0, 10] mm, got {self.slice_planes}, {self.slice_thickness_m * 1e3:g} mm")

    @property
    def slice_offsets_m(self) -> np.ndarray:
        """``(slice_planes,)`` elevation offsets (probe ``y``) of the sub-planes over +-1 slice thickness, metres."""
        if self.slice_planes == 1:
            return np.zeros(1)
        return np.linspace(-self.slice_thickness_m, self.slice_thickness_m, self.slice_planes)

    @property
    def slice_weights(self) -> np.ndarray:
        """``(slice_planes,)`` power weights of the sub-planes (Gaussian profile, sum 1)."""
        sigma = self.slice_thickness_m / 2.355
        if self.slice_planes == 1 or sigma == 0:
            return np.ones(1) / self.slice_planes if self.slice_planes == 1 else np.eye(1, self.slice_planes, self.slice_planes // 2)[0]
        w = np.exp(-0.5 * (self.slice_offsets_m / sigma) ** 2)
        return w / w.sum()

    @property
    def is_fan(self) -> bool:
        """Whether the lines form a fan (convex probe)."""
        return self.probe.is_convex

    @property
    def sample_depths_m(self) -> np.ndarray:
        """``(n_samples,)`` depth of each sample along its line from the element, metres (cell centres)."""
        dz = self.depth_m / self.n_samples
        return (np.arange(self.n_samples) + 0.5) * dz

    @property
    def line_angles_rad(self) -> np.ndarray:
        """``(n_lines,)`` steering angle of each line about probe ``y`` (0 for a linear array)."""
        if not self.is_fan:
            return np.zeros(self.n_lines)
        half = math.radians(self.fan_deg) / 2
        return (np.arange(self.n_lines) + 0.5) / self.n_lines * 2 * half - half

    @property
    def line_positions_m(self) -> np.ndarray:
        """``(n_lines,)`` position of each element along the array (probe ``x``), metres.

        For the fan, the arc length along the tip from its centre.
        """
        if not self.is_fan:
            pitch = self.probe.face_length_m / self.n_lines
            return (np.arange(self.n_lines) + 0.5) * pitch - self.probe.face_length_m / 2
        return float(self.probe.tip_radius_m) * self.line_angles_rad

    def lines(self) -> tuple[np.ndarray, np.ndarray]:
        """Element centres and beam directions in the probe frame.

        Returns:
            ``(origins (n_lines, 3) m, directions (n_lines, 3) unit)``.
        """
        if not self.is_fan:
            origins = np.column_stack([self.line_positions_m, np.zeros(self.n_lines), np.zeros(self.n_lines)])
            directions = np.tile([0.0, 0.0, 1.0], (self.n_lines, 1))
            return origins, directions
        r = float(self.probe.tip_radius_m)
        a = self.line_angles_rad
        directions = np.column_stack([np.sin(a), np.zeros_like(a), np.cos(a)])
        origins = np.column_stack([r * np.sin(a), np.zeros_like(a), r * (np.cos(a) - 1.0)])
        return origins, directions

    def element_points(self) -> np.ndarray:
        """``(n_lines, elevation_samples, 3)`` points across each element's face, probe frame, metres."""
        origins, _ = self.lines()
        w = self.probe.face_width_m
        ys = np.linspace(-w / 2, w / 2, self.elevation_samples) if self.elevation_samples > 1 else np.zeros(1)
        pts = np.repeat(origins[:, None, :], len(ys), axis=1)
        pts[:, :, 1] = ys[None, :]
        return pts

    def describe(self) -> dict:
        """JSON-ready settings (degrees, millimetres, MHz)."""
        d = {"probe": self.probe.name, "lines": int(self.n_lines), "samples": int(self.n_samples), "depth_mm": self.depth_m * 1e3, "frequency_mhz": self.frequency_mhz}
        if self.is_fan:
            d["fan_deg"] = self.fan_deg
        return d


def transducer_for(probe: ProbeGeometry, n_lines: int = 128, n_samples: int = 256, depth_m: float | None = None, frequency_mhz: float | None = None) -> Transducer:
    """The default :class:`Transducer` of ``probe`` (see :data:`DEFAULTS`), with overrides.

    Raises:
        ImagingConfigError: a setting out of range (the message names it).
    """
    depth, freq, fan = DEFAULTS.get(probe.name, DEFAULTS["convex" if probe.is_convex else "linear"])
    return Transducer(
        probe=probe,
        n_lines=n_lines,
        n_samples=n_samples,
        depth_m=depth if depth_m is None else depth_m,
        frequency_mhz=freq if frequency_mhz is None else frequency_mhz,
        fan_deg=fan if probe.is_convex else None,
    )
