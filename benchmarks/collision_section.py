"""A section through a body's skin and the two collision hulls: what the probe can feel.

``python benchmarks/collision_section.py --body H0 --region ribs --out section.png`` cuts the skin
(the body's mesh), the fixed 45 mm patch (``collision="patch"``) and the hull under the linear
probe's footprint (``collision="footprint"``, :mod:`sim.footprint`) with the plane through the
contact point spanned by the probe's x axis and its axis, at each in-plane tilt of ``--tilts-deg``
(the nominal frame, out-plane 0), and draws the three sections with the probe's face where its
axis meets the hull, in millimetres from the contact point. The README's Bodies section shows
H0's lower ribs.
"""

from __future__ import annotations

import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import trimesh  # noqa: E402

from sim.bodies import body_scene  # noqa: E402
from sim.frames import probe_rotation  # noqa: E402
from sim.probes import get_probe  # noqa: E402


def section_mm(mesh: trimesh.Trimesh, origin: np.ndarray, rotation: np.ndarray) -> list[np.ndarray]:
    """The mesh's section by the plane through ``origin`` normal to probe ``y``, as polylines in
    the probe's (x, axis) coordinates, millimetres."""
    path = mesh.section(plane_origin=origin, plane_normal=rotation[:, 1])
    if path is None:
        return []
    lines = []
    for entity in path.entities:
        pts = path.vertices[entity.points] - origin
        lines.append(np.column_stack([pts @ rotation[:, 0], pts @ rotation[:, 2]]) * 1e3)
    return lines


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--body", default="H0")
    p.add_argument("--region", default="ribs")
    p.add_argument("--tilts-deg", nargs="+", type=float, default=[0.0, 20.0])
    p.add_argument("--out", default="collision_section.png")
    args = p.parse_args()
    probe = get_probe("linear")
    patch = body_scene(args.body, args.region, collision="patch")
    footprint = body_scene(args.body, args.region, collision="footprint")
    c = footprint.contact_point_m
    skin = footprint.surface_mesh.submesh([np.nonzero(np.linalg.norm(footprint.surface_mesh.triangles_center - c, axis=1) < 0.08)[0]], append=True)
    fig, axes = plt.subplots(1, len(args.tilts_deg), figsize=(6.0 * len(args.tilts_deg), 4.2), squeeze=False)
    for ax, tilt in zip(axes[0], args.tilts_deg):
        r = probe_rotation(tilt, 0.0, footprint.nominal)
        hull = footprint.posed_hull(r, probe)
        for lines, style, label in (
            (section_mm(skin, c, r), dict(color="0.2", lw=2.0), "skin (the body's mesh)"),
            (section_mm(patch.patch_hull, c, r), dict(color="tab:red", lw=1.2, ls="--"), "fixed 45 mm patch"),
            (section_mm(hull, c, r), dict(color="tab:blue", lw=1.5), "hull under the footprint"),
        ):
            for k, line in enumerate(lines):
                ax.plot(line[:, 0], line[:, 1], label=label if k == 0 else None, **style)
        # The face where it first meets the footprint hull coming down its axis: the least axis
        # coordinate of the hull's section under the face (densified: a facet spans the face).
        half = probe.face_length_m / 2 * 1e3
        dense = np.vstack([np.linspace(a, b, 50) for line in section_mm(hull, c, r) for a, b in zip(line[:-1], line[1:])])
        top = float(dense[np.abs(dense[:, 0]) <= half, 1].min())
        ax.plot([-half, half], [top, top], color="tab:green", lw=4, solid_capstyle="butt", label="linear probe's face")
        ax.set_title(f"{args.body} {args.region}, in-plane {tilt:+.0f} deg (probe frame)")
        ax.set_xlabel("along the probe's x, mm")
        ax.set_ylabel("along the probe's axis (into the body), mm")
        ax.set_xlim(-50, 50)
        ax.set_ylim(25, -25)  # into the body downward
        ax.set_aspect("equal", adjustable="box")
        ax.grid(alpha=0.3)
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=4, fontsize=9, frameon=False)
    fig.tight_layout(rect=(0.0, 0.07, 1.0, 1.0))
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
