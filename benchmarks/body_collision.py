"""Body collision geometries compared by frictionless statics on a body's midline.

``python benchmarks/body_collision.py --body H1`` holds the linear probe on the suprapubic point
(friction 0, noise 0, nominal frame aligned for each rotation) at in-plane and out-plane tilts of
-10 ... 10 deg, for each collision geometry of :class:`sim.body_scene.BodyScene` (``patch``, ``footprint``,
``trimesh``, ``vhacd``), and prints the lateral/axial force ratios, the angle between the force
and the skin's normal under the contact (which is 0 for a frictionless contact), and the time to
build the scene in PyBullet. On the midline mirrored out-plane tilts must give mirrored ``fy``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from sim.bodies import body_scene
from sim.body_scene import COLLISIONS
from sim.errors import MeasurementError
from sim.frames import angle_between_deg, probe_rotation
from sim.ground_truth import ray_cast_surface
from sim.probes import get_probe
from sim.sensing import NOISELESS
from sim.simulator import PROBE_LINK, ProbeSimulator
from sim.tissue import TissueContact

TILTS_DEG = (-10.0, -5.0, -2.0, 0.0, 2.0, 5.0, 10.0)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--body", default="H1")
    p.add_argument("--collisions", nargs="+", choices=COLLISIONS, default=list(COLLISIONS))
    args = p.parse_args()
    for collision in args.collisions:
        for rotation in ("in-plane", "out-plane"):
            scene = body_scene(args.body, "suprapubic", tissue=TissueContact(friction=0.0), collision=collision, align=rotation)
            t0 = time.perf_counter()
            sim = ProbeSimulator(scene, get_probe("linear"), noise=NOISELESS)
            print(f"{args.body} {collision} {rotation}: build {time.perf_counter() - t0:.2f} s")
            for a in TILTS_DEG:
                angles = (a, 0.0) if rotation == "in-plane" else (0.0, a)
                try:
                    r = sim.measure(*angles)
                except MeasurementError as exc:
                    print(f"  {a:+5.1f}  {type(exc).__name__}: {exc}")
                    continue
                f = r.true_force_n
                pts = sim.client.getContactPoints(bodyA=sim.rig_id, linkIndexA=PROBE_LINK)
                centre = np.mean([q[6] for q in pts], axis=0)
                local = ray_cast_surface(scene.surface_mesh, centre, np.array([0.0, 0.0, -1.0]), intersector=scene.ray_engine)[1]
                off = angle_between_deg(probe_rotation(*angles, scene.nominal) @ f, -local)
                print(f"  {a:+5.1f}  fx/fz {f[0] / f[2]:+.4f}  fy/fz {f[1] / f[2]:+.4f}  force vs skin normal {off:5.2f} deg  points {r.contact_points}")
            sim.close()


if __name__ == "__main__":
    main()
