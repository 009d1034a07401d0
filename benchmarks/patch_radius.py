"""The body's collision patch radius: bridged concave skin against the face reaching the patch's rim.

``python benchmarks/patch_radius.py`` builds each body scene's convex collision patch
(:class:`sim.scenes._MeshSurface`) with ``patch_radius_m`` set to each radius, holds
each probe (friction 0, noise 0, the vertical nominal frame) at tilts up to 45 deg, and prints
the angle between the force it reads and the skin's own normal (ray cast on the body's mesh)
under its contacts, which is 0 for a frictionless contact on the real skin. Two errors trade off:
a wide patch bridges concave skin the face never touches (the facet leans off the skin), a
narrow one puts the rim of the hull within reach of a steeply tilted face (its end rests on the
rim, and the force points anywhere). Also printed: the facet's lean at the contact point
(``collision_normal_error_deg``). The last rows are the hull under the probe's footprint
(``collision="footprint"``, :mod:`sim.footprint`), which has no radius to trade.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from sim.bodies import body_scene
from sim.errors import MeasurementError
from sim.frames import angle_between_deg, probe_rotation
from sim.ground_truth import ray_cast_surface
from sim.probes import get_probe
from sim.sensing import NOISELESS
from sim.simulator import PROBE_LINK, ProbeSimulator
from sim.tissue import TissueContact

POSES_DEG = ((-45.0, 0.0), (-30.0, 0.0), (0.0, 0.0), (30.0, 0.0), (45.0, 0.0), (0.0, 45.0), (30.0, 30.0))


def off_skin_normal_deg(scene, sim: ProbeSimulator, in_deg: float, out_deg: float) -> float:
    """Angle between the frictionless force at a pose and the skin's normal under its contacts;
    NaN where the reading fails (a ``MeasurementError``: printed as ``fail``)."""
    try:
        reading = sim.measure(in_deg, out_deg)
    except MeasurementError:
        return math.nan
    pts = sim.client.getContactPoints(bodyA=sim.rig_id, linkIndexA=PROBE_LINK)
    centre = np.mean([p[6] for p in pts], axis=0)  # positionOnB: on the collision patch
    normal = ray_cast_surface(scene.surface_mesh, centre, np.array([0.0, 0.0, -1.0]), intersector=scene.ray_engine)[1]
    force_world = probe_rotation(in_deg, out_deg, scene.nominal) @ reading.true_force_n
    return angle_between_deg(force_world, -normal)


def _cell(value: float) -> str:
    return " fail" if math.isnan(value) else f"{value:5.1f}"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--radii-mm", nargs="+", type=float, default=[25.0, 30.0, 35.0, 45.0])
    p.add_argument("--bodies", nargs="+", default=["H0", "H2"])
    p.add_argument("--regions", nargs="+", default=["llq", "ribs"])
    p.add_argument("--no-footprint", action="store_true", help="leave out the footprint hull's rows (sim/footprint.py)")
    args = p.parse_args()
    poses = " ".join(f"{a:+.0f}/{b:+.0f}" for a, b in POSES_DEG)
    print(f"force off the skin normal (deg) at in/out-plane poses {poses}; facet lean under the linear / convex probe")
    geometries = [("patch", radius) for radius in args.radii_mm] + ([] if args.no_footprint else [("footprint", None)])
    for collision, radius in geometries:
        for name in args.bodies:
            for region in args.regions:
                kw = {"patch_radius_m": radius / 1000.0} if radius is not None else {}
                scene = body_scene(name, region, tissue=TissueContact(friction=0.0), collision=collision, **kw)
                row, leans = [], []
                for probe in ("linear", "convex"):
                    leans.append(angle_between_deg(scene.collision_normal(get_probe(probe)), scene.true_normal()))
                    with ProbeSimulator(scene, get_probe(probe), noise=NOISELESS) as s:
                        row.append([off_skin_normal_deg(scene, s, a, b) for a, b in POSES_DEG])
                label = f"{radius:4.0f} mm" if radius is not None else "footprint"
                print(
                    f"{label:9s} {name} {region:10s} facet lean {leans[0]:5.2f} / {leans[1]:5.2f} | linear "
                    + " ".join(_cell(v) for v in row[0]) + " | convex " + " ".join(_cell(v) for v in row[1]),
                    flush=True,
                )


if __name__ == "__main__":
    main()
