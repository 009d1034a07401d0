"""Scan conversion: from scan-line space (``n_samples x n_lines``) to a picture in the imaging plane.

The picture's pixels are square, in the probe's imaging plane (probe ``x`` across, depth down,
origin at the face centre). For the linear array that is a resampling; for the convex fan each
pixel is mapped to its radius and angle about the centre of the tip's arc, and OpenCV's ``remap``
interpolates the scan lines there; pixels outside the fan are 0. The maps are computed once per
transducer.
"""

from __future__ import annotations

import math
import numbers

import cv2
import numpy as np

from imaging.errors import ImagingConfigError
from imaging.transducer import Transducer


class ScanConverter:
    """Converts scan-line images of one transducer to the imaging plane.

    Args:
        transducer: the array.
        height_px: picture height in pixels (the full imaging depth), ``>= 8``.
    """

    def __init__(self, transducer: Transducer, height_px: int = 400) -> None:
        if isinstance(height_px, bool) or not isinstance(height_px, (numbers.Integral, np.integer)) or not 8 <= height_px <= 8192:
            raise ImagingConfigError(f"scan-converted height must be an integer in [8, 8192] px, got {height_px!r}")
        t = transducer
        self.transducer = t
        n_s, n_l = t.n_samples, t.n_lines
        dz = t.depth_m / n_s
        if not t.is_fan:
            top, bottom = 0.0, t.depth_m
            half_w = t.probe.face_length_m / 2
        else:
            r = float(t.probe.tip_radius_m)
            half = math.radians(t.fan_deg) / 2
            rho_max = r + t.depth_m
            top = -r * (1 - math.cos(half)) if half < math.pi / 2 else -r
            bottom = rho_max - r
            half_w = rho_max * math.sin(min(half, math.pi / 2))
        self.pixel_m = (bottom - top) / height_px
        width_px = max(int(round(2 * half_w / self.pixel_m)), 1)
        xs = (np.arange(width_px) + 0.5) * self.pixel_m - half_w
        zs = (np.arange(height_px) + 0.5) * self.pixel_m + top
        X, Z = np.meshgrid(xs, zs)
        if not t.is_fan:
            pitch = t.probe.face_length_m / n_l
            map_x = (X + half_w) / pitch - 0.5
            map_y = Z / dz - 0.5
        else:
            rho = np.hypot(X, Z + r)
            theta = np.arctan2(X, Z + r)
            map_x = (theta + half) / (2 * half) * n_l - 0.5
            map_y = (rho - r) / dz - 0.5
        self.extent_m = (-half_w, half_w, bottom, top)  # matplotlib's imshow extent (left, right, bottom, top)
        self._map_x = map_x.astype(np.float32)
        self._map_y = map_y.astype(np.float32)

    @property
    def shape(self) -> tuple[int, int]:
        """``(height_px, width_px)`` of the pictures."""
        return self._map_x.shape

    def convert(self, image: np.ndarray) -> np.ndarray:
        """The picture of a scan-line image (``n_samples x n_lines``; float or uint8)."""
        img = np.asarray(image)
        if img.shape != (self.transducer.n_samples, self.transducer.n_lines):
            raise ImagingConfigError(f"scan conversion expects {self.transducer.n_samples} x {self.transducer.n_lines}, got {img.shape}")
        if img.dtype not in (np.uint8, np.float32):
            img = img.astype(np.float32)
        return cv2.remap(img, self._map_x, self._map_y, interpolation=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
