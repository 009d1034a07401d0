"""Score-against-angle sweeps: each image-quality score along each rotation axis, with the force
optimum beside the image optimum.

:func:`sweep_axis` holds one angle at 0 and steps the other; at each angle it takes the pose from
a simulator's settled reading when a :class:`~sim.simulator.ProbeSimulator` is given (and records
the reading's force tilt ``atan(|f_lat| / f_z)``, whose minimum is the force optimum), otherwise
from geometry (:meth:`~imaging.pose.ProbePose.at_angles`). :func:`plot_sweep` draws every score
against both angles; :func:`contact_sheet` tiles scan-converted images with their angles.
"""

from __future__ import annotations

import math
from typing import Any

import cv2
import numpy as np

from imaging.errors import ImagingError
from imaging.pose import ProbePose
from imaging.quality import ImageQuality
from imaging.scan_conversion import ScanConverter

AXES = ("in_plane", "out_plane")


def sweep_axis(quality: ImageQuality, axis: str, angles_deg: np.ndarray, simulator=None, keep_images: bool = False) -> dict[str, Any]:
    """Evaluate every score at each angle of one axis (the other held at 0).

    Args:
        quality: the image-quality callable (its selected score is the image objective).
        axis: ``"in_plane"`` or ``"out_plane"``.
        angles_deg: ``(n,)`` angles, degrees.
        simulator: optional force simulator; its settled readings give the poses and the force tilt.
        keep_images: keep each :class:`~imaging.quality.QualityReport` (for a contact sheet).

    Returns:
        ``{"axis", "angles_deg", "scores": {name: [...]}, "quality": [...], "flags": [[...]],
        "force_tilt_deg": [...] or None, "image_optimum_deg", "force_optimum_deg", "reports"}``.
    """
    scores: dict[str, list[float]] = {}
    values, flags, tilt, reports = [], [], [], []
    for a in np.asarray(angles_deg, dtype=float):
        ang = (a, 0.0) if axis == "in_plane" else (0.0, a)
        if simulator is not None:
            reading = simulator.measure(*ang)
            pose = ProbePose.from_reading(quality.scene, quality.probe, reading)
            fx, fy, fz = (float(v) for v in reading.force_n)
            tilt.append(math.degrees(math.atan2(math.hypot(fx, fy), fz)))
        else:
            pose = quality.pose_at(*ang)
        rep = quality.evaluate(pose)
        for k, v in rep.scores.items():
            scores.setdefault(k, []).append(float(v))
        values.append(float(rep.quality))
        flags.append(rep.flags)
        if keep_images:
            reports.append(rep)
    angles = [float(a) for a in angles_deg]
    i_img = int(np.argmax(values))
    out = {
        "axis": axis,
        "angles_deg": angles,
        "score": quality.score,
        "quality": values,
        "scores": scores,
        "flags": flags,
        "force_tilt_deg": tilt or None,
        "image_optimum_deg": angles[i_img],
        "image_optimum_quality": values[i_img],
        "force_optimum_deg": angles[int(np.argmin(tilt))] if tilt else None,
        "reports": reports,
    }
    return out


def plot_sweep(sweeps: list[dict[str, Any]], path: str, title: str) -> None:
    """Every score against each swept angle, one panel per axis; both optima marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(sweeps), figsize=(6.2 * len(sweeps), 4.4), squeeze=False)
    for ax, sw in zip(axes[0], sweeps):
        a = sw["angles_deg"]
        for name, vals in sorted(sw["scores"].items()):
            if name == "target_cnr":
                continue
            style = dict(lw=2.4, color="k") if name == sw["score"] else dict(lw=1.2)
            ax.plot(a, vals, marker=".", label=name + (" (objective)" if name == sw["score"] else ""), **style)
        ax.set_xlabel(f"{sw['axis'].replace('_', '-')} angle (deg)")
        ax.set_ylabel("score (0-1)")
        ax.set_ylim(-0.02, 1.02)
        ax.axvline(sw["image_optimum_deg"], color="k", ls="--", lw=1, label=f"image optimum {sw['image_optimum_deg']:+.1f} deg")
        if sw.get("force_optimum_deg") is not None:
            ax.axvline(sw["force_optimum_deg"], color="tab:red", ls=":", lw=1.5, label=f"force optimum {sw['force_optimum_deg']:+.1f} deg")
        if "target_cnr" in sw["scores"]:
            ax2 = ax.twinx()
            ax2.plot(a, sw["scores"]["target_cnr"], color="tab:gray", ls="-.", lw=1, label="target_cnr (right axis)")
            ax2.set_ylabel("target CNR")
            ax2.legend(loc="upper right", fontsize=7)
        ax.legend(loc="upper left", fontsize=7)
        ax.grid(alpha=0.3)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    try:
        fig.savefig(path, dpi=110)
    except OSError as exc:
        raise ImagingError(f"cannot write {path!r}: {exc.strerror or exc}") from None
    finally:
        plt.close(fig)


def contact_sheet(rows: list[list[tuple[str, np.ndarray]]], path: str) -> None:
    """Tile labelled 8-bit pictures (rows of ``(label, image)``) into one PNG."""
    h = max(img.shape[0] for row in rows for _, img in row)
    w = max(img.shape[1] for row in rows for _, img in row)
    tiles = []
    for row in rows:
        line = []
        for label, img in row:
            tile = np.zeros((h + 18, w), dtype=np.uint8)
            tile[18 : 18 + img.shape[0], : img.shape[1]] = img
            cv2.putText(tile, label, (3, 13), cv2.FONT_HERSHEY_SIMPLEX, 0.38, 255, 1, cv2.LINE_AA)
            line.append(np.pad(tile, ((2, 2), (2, 2)), constant_values=90))
        while len(line) < max(len(r) for r in rows):
            line.append(np.full_like(line[0], 90))
        tiles.append(np.hstack(line))
    write_png(path, np.vstack(tiles))


def write_png(path: str, image: np.ndarray) -> None:
    """Write ``image`` to ``path`` with OpenCV, which returns ``False`` instead of raising.

    Raises:
        ImagingError: the file was not written.
    """
    try:
        written = cv2.imwrite(path, image)
    except cv2.error as exc:
        raise ImagingError(f"cannot write {path!r}: {' '.join(str(exc).split())[:200]}") from None
    if not written:
        raise ImagingError(f"cannot write {path!r} (OpenCV wrote nothing: is its directory writable?)")


def picture(report, converter: ScanConverter) -> np.ndarray:
    """The scan-converted 8-bit B-mode picture of a :class:`~imaging.quality.QualityReport`."""
    return converter.convert(report.image.to_uint8())
