"""``python -m sim.measure``: hold the probe at given angles and print the settled wrench.

Example::

    python -m sim.measure --surface tilted --tilt-deg 10 0 --probe linear --angles-deg 4 0 --json

prints ``{"force_n": [fx, fy, fz], "torque_nm": [tx, ty, tz], "contact": true, "settle_steps": 53,
"ms": 4.2, ...}``: forces in the probe frame (N, ``fz > 0`` pressing), moments about the wrist
sensor (N m), sensor noise included (``--noise-n 0`` for the noise-free reading).
"""

from __future__ import annotations

import json
import sys

from sim.cli import (
    OneLineArgumentParser,
    add_scene_arguments,
    check_render_dir,
    finite_float,
    probe_from_args,
    run_cli,
    scene_from_args,
    seed_int,
    simulator_from_args,
)
from sim.errors import SimError

PROG = "python -m sim.measure"


def build_parser() -> OneLineArgumentParser:
    p = OneLineArgumentParser(prog=PROG, description="Hold the probe at the given angles, press it to the desired force and print the wrist wrench.")
    add_scene_arguments(p)
    p.add_argument("--angles-deg", nargs=2, type=finite_float, default=(0.0, 0.0), metavar=("IN", "OUT"), help="in-plane and out-plane probe angles, degrees (default: 0 0)")
    p.add_argument(
        "--rotation",
        choices=("in-plane", "out-plane", "both"),
        default=None,
        help="with --surface body: the search the body's nominal frame is set up for (--nominal auto or aligned): a 1-D one turns the unsearched axis to the normal (default: both, the vertical frame)",
    )
    p.add_argument("--seed", type=seed_int, default=0, help="seed of the sensor noise (default: 0)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    for a in args.angles_deg:
        if abs(a) > 45.0:
            raise SimError(f"--angles-deg must be within [-45, 45] deg, got {list(args.angles_deg)}")
    if args.rotation is not None and args.surface != "body":
        raise SimError(f"--rotation applies to --surface body (it sets up the body's nominal frame), not --surface {args.surface}")
    args.rotation = args.rotation or "both"
    scene = scene_from_args(args)
    scene.check_probe(probe_from_args(args))
    check_render_dir(args)  # last: a refused command leaves no directory behind
    with simulator_from_args(args, scene, seed=args.seed) as sim:
        reading = sim.measure(*args.angles_deg)
        if args.render is not None:
            from sim.render import render_frames

            render_frames(sim, args.render, "measure")
    out = reading.as_dict()
    if args.json:
        print(json.dumps(out))
    else:
        fx, fy, fz = out["force_n"]
        tx, ty, tz = out["torque_nm"]
        print(f"{scene.name} / {args.probe} at in-plane {args.angles_deg[0]:g} deg, out-plane {args.angles_deg[1]:g} deg")
        print(f"  force  [fx, fy, fz] = [{fx:+.4f}, {fy:+.4f}, {fz:+.4f}] N (probe frame)")
        print(f"  torque [tx, ty, tz] = [{tx:+.5f}, {ty:+.5f}, {tz:+.5f}] N m (about the wrist sensor)")
        print(f"  settled in {out['settle_steps']} steps, {out['ms']:.1f} ms, {out['contact_points']} contact points")
    return 0


if __name__ == "__main__":
    sys.exit(run_cli(PROG, main))
