"""Rules for clipping the friction circle's centre into the centre-of-pressure bracket, replayed.

``python benchmarks/bracket_rules.py`` runs ``best`` (default settings) on the phantoms at several
sensor noise levels and on the anny bodies at the default noise, records every run's readings,
and replays the recommendation over them under each rule. The BO's choices do not depend on the
returned pose, so every rule sees the same readings and only the last step differs:

* ``none``: the circle's centre as fitted (``recommend="friction-circle-unbracketed"``);
* ``clip``: clipped into the bracket whatever its support (the rule before session 25);
* ``count``: moved only if the centre contradicts more readings than the bracket by more than the
  bracket's own count of contradictions (no noise model);
* ``supported``: :meth:`rusopt_mobo.pressure_bracket.PressureBracket.supported_clip`, the rule
  ``best`` uses: moved only if, each sign weighed by ``log((1 - p) / p)`` with ``p`` the
  probability the sensor's noise flipped it (from the centre of pressure's SD in the reading's
  info), the bracket is at least 20 times likelier than the centre's side;
* ``abstain-2sd``: every offset within 2 SDs of the tip counts as zero, then ``clip``.

Prints mean / worst angular error per group. ``--quick``: one seed, linear probe, no bodies.
"""

from __future__ import annotations

import argparse
from collections import defaultdict

import numpy as np
import torch

from rusopt_mobo import SearchSpace
from rusopt_mobo.friction_circle import fit_friction_circle, force_normals_of, pinned_angles, pressure_centre_sds_of, pressure_centres_of
from rusopt_mobo.pressure_bracket import brackets_of_readings
from sim.bodies import load_body
from sim.body_scene import BodyScene
from sim.errors import MeasurementError
from sim.probes import get_probe
from sim.scenes import PlanarPhantom, RoughPhantom, TiltedPhantom
from studies.methods import get_method
from studies.noise_sweep import noise_model
from studies.normalization import angular_error_deg, run_normalization
from studies.paper_protocol import tilt_for_run
from studies.progress import progress_bar
from studies.runtime import configure_torch

RULES = ("none", "clip", "count", "supported", "abstain-2sd")
LIMITS = (-15.0, 15.0)


def _phantom(surface: str, rotation: str, seed: int):
    if surface == "planar":
        return PlanarPhantom()
    if surface == "rough":
        return RoughPhantom(seed=seed)
    if rotation == "both":
        return TiltedPhantom(tilt_deg=tuple(np.random.default_rng(2000 + seed).uniform(-10.0, 10.0, 2)))
    return TiltedPhantom(tilt_deg=tilt_for_run(LIMITS, rotation, seed))


def recommend(run: dict, rule: str) -> dict[str, float]:
    """The run's returned angles under ``rule`` (in the bounds)."""
    hist, space = run["history"], run["space"]
    ok = [e for e in hist if e.failed is None]
    offsets = pressure_centres_of(hist)
    circle = fit_friction_circle(force_normals_of(hist), offsets, pinned=pinned_angles(space))
    centre = {n: float(circle.centre[("in_plane", "out_plane").index(n)]) for n in space.names}
    if rule != "none":
        x = torch.stack([torch.as_tensor(e.x_deg, dtype=torch.double).reshape(-1) for e in ok])
        sds = pressure_centre_sds_of(hist)
        flat = ("x", "y") if run["probe"].name == "linear" else ("y",)
        votes = offsets
        if rule == "abstain-2sd":
            votes = torch.where(offsets.abs() >= 2.0 * sds, offsets, torch.zeros_like(offsets))
        # The reach test reads the offsets as measured: which axes bracket does not change.
        axes = brackets_of_readings(x, offsets, space.names, flat_face_axes=flat)
        weighed = brackets_of_readings(x, offsets, space.names, flat_face_axes=flat, offset_sds_mm=sds)
        abstained = brackets_of_readings(x, votes, space.names, flat_face_axes=flat, min_edge_reach_mm=0.0)
        for name in axes:
            if rule == "supported":
                centre[name] = weighed[name].supported_clip(centre[name])
                continue
            b = abstained[name] if rule == "abstain-2sd" else axes[name]
            target = b.clip(centre[name])
            if rule == "count" and target != centre[name] and b.contradictions(centre[name]) - b.disagreements <= b.disagreements:
                target = centre[name]
            centre[name] = target
    lo, hi = space.bounds_deg
    out = {"in_plane": 0.0, "out_plane": 0.0}
    out.update({n: min(max(centre[n], float(lo[i])), float(hi[i])) for i, n in enumerate(space.names)})
    return out


def record_runs(quick: bool) -> list[dict]:
    """Run ``best`` over the grid and keep every run's readings."""
    configure_torch()
    probes = ("linear",) if quick else ("linear", "convex")
    seeds = range(1) if quick else range(5)
    plan = []
    for probe_name in probes:
        for rotation in ("in-plane", "out-plane", "both"):
            for surface in ("planar", "tilted", "rough"):
                for noise in (0.01, 0.03, 0.1, 0.2):
                    for seed in seeds:
                        plan.append(("phantoms", probe_name, rotation, surface, noise, seed))
            if not quick:
                for body in ("H0", "H1", "H2"):
                    for region in ("suprapubic", "left-lower-quadrant"):
                        for seed in range(2):
                            plan.append(("bodies", probe_name, rotation, (body, region), 0.01, seed))
    runs = []
    with progress_bar(len(plan), "bracket rules") as bar:
        for group, probe_name, rotation, surface, noise_n, seed in plan:
            probe = get_probe(probe_name)
            space = SearchSpace(rotation=rotation, limits_deg=LIMITS)
            method = get_method("best", dim=space.dim, probe=probe, rotation=space.rotation)
            if group == "bodies":
                scene = BodyScene(body=load_body(surface[0]), region=surface[1], align=None if rotation == "both" else rotation)
            else:
                scene = _phantom(surface, rotation, seed)
            history: list = []
            noise = noise_model(noise_n)
            try:
                run_normalization(scene, probe, space, method, budget=30 if space.dim == 1 else 40, seed=seed, noise=noise, callback=history.append)
            except MeasurementError:
                bar.update(1)
                continue
            runs.append({"group": group, "dim": "2-D" if space.dim == 2 else "1-D", "noise_n": noise_n, "history": history, "space": space, "scene": scene, "probe": probe, "noise": noise})
            bar.update(1)
    return runs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="one seed, linear probe, no bodies")
    args = parser.parse_args()
    runs = record_runs(args.quick)
    errors: dict[tuple, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    for run in runs:
        key = (run["group"], run["dim"], run["noise_n"])
        for rule in RULES:
            a = recommend(run, rule)
            errors[key][rule].append(angular_error_deg(run["scene"], a["in_plane"], a["out_plane"]))
    print(f"{'runs':<24} {'n':>3}  " + "  ".join(f"{r:>14}" for r in RULES) + "   (mean / worst, deg)")
    for key in sorted(errors):
        group, dim, noise_n = key
        row = errors[key]
        print(f"{group + ' ' + dim + f', {noise_n:g} N':<24} {len(row['none']):>3}  " + "  ".join(f"{np.mean(row[r]):6.3f} / {np.max(row[r]):5.2f}" for r in RULES))


if __name__ == "__main__":
    main()
