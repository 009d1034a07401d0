"""The default method on the bodies with each collision geometry: the fixed patch against the footprint hull.

``python benchmarks/collision_runs.py`` runs ``python -m studies.normalize`` in-process (the CLI's
own path: scene flags, ``--nominal auto``, the default method, budget 30) on anny's H0-H2 at the
four regions, both probes, in-plane, out-plane and 2-D searches, ``--seeds`` seeds each, once with
``--body-collision patch`` and once with ``--body-collision footprint`` (:mod:`sim.footprint`), and
prints every pair of runs, then the mean and worst angular error per probe and search and per
region, with the mean above the searched space's error floor (the part a method can remove).
``--csv FILE`` also writes the rows.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import io
import itertools
import json

import numpy as np

from sim.phenotypes import NAMED_BODIES
from sim.regions import REGIONS
from studies.normalize import run as normalize
from studies.progress import progress_bar

COLLISIONS = ("patch", "footprint")
ROTATIONS = ("both", "in-plane", "out-plane")


def run_one(body: str, region: str, probe: str, rotation: str, seed: int, collision: str) -> dict:
    """One ``studies.normalize --json`` run; its record, or ``{"error": line}`` when it exits 2 (a
    refused flag or a failed run: the CLI's one line)."""
    argv = ["--surface", "body", "--body", body, "--region", region, "--probe", probe, "--rotation", rotation,
            "--seed", str(seed), "--body-collision", collision, "--json"]
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            normalize(argv)
        except SystemExit:
            pass
    text = out.getvalue().strip()
    return json.loads(text) if text else {"error": err.getvalue().strip().splitlines()[-1]}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--bodies", nargs="+", choices=NAMED_BODIES, default=list(NAMED_BODIES))
    p.add_argument("--regions", nargs="+", choices=REGIONS, default=list(REGIONS))
    p.add_argument("--seeds", type=int, default=2)
    p.add_argument("--csv", metavar="FILE", default=None)
    args = p.parse_args()
    cases = list(itertools.product(args.bodies, args.regions, ("linear", "convex"), ROTATIONS, range(args.seeds)))
    rows = []
    with progress_bar(len(cases) * len(COLLISIONS), "collision runs") as bar:
        for body, region, probe, rotation, seed in cases:
            row = {"body": body, "region": region, "probe": probe, "rotation": rotation, "seed": seed}
            for collision in COLLISIONS:
                rec = run_one(body, region, probe, rotation, seed, collision)
                bar.update()
                if "error" in rec:
                    row[f"{collision}_error_deg"], row[f"{collision}_floor_deg"], row[f"{collision}_failure"] = np.nan, np.nan, rec["error"]
                    continue
                row[f"{collision}_error_deg"] = rec["angular_error_deg"]
                row[f"{collision}_floor_deg"] = rec["error_floor_deg"]
                row[f"{collision}_lean_deg"] = rec["collision_normal_error_deg"]
                row[f"{collision}_failed_readings"] = rec["failed_evaluations"]
            rows.append(row)
            bar.write(
                f"{body} {region:22s} {probe:6s} {rotation:9s} seed {seed}: "
                + " | ".join(f"{c} {row[f'{c}_error_deg']:6.2f} (floor {row[f'{c}_floor_deg']:.2f})" for c in COLLISIONS)
            )
    groups = {}
    for r in rows:
        for key in ((r["probe"], r["rotation"]), ("all", r["region"]), ("all", "all")):
            groups.setdefault(key, []).append(r)
    print("\nangular error, deg: mean / worst / mean above the floor (runs)")
    for key, members in sorted(groups.items()):
        cells = []
        for c in COLLISIONS:
            e = np.array([m[f"{c}_error_deg"] for m in members], dtype=float)
            f = np.array([m[f"{c}_floor_deg"] for m in members], dtype=float)
            cells.append(f"{c} {np.nanmean(e):5.2f} / {np.nanmax(e):5.2f} / {np.nanmean(e - f):5.2f}")
        failed = sum(int(np.isnan(m[f"{c}_error_deg"])) for m in members for c in COLLISIONS)
        print(f"{key[0]:7s} {key[1]:22s} ({len(members)}): " + " | ".join(cells) + (f" | {failed} failed" if failed else ""))
    if args.csv:
        with open(args.csv, "w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=sorted({k for r in rows for k in r}))
            writer.writeheader()
            writer.writerows(rows)


if __name__ == "__main__":
    main()
