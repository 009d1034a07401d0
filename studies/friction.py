"""``python -m studies.friction``: how friction shapes the force readings, tilt by tilt.

For each friction coefficient the probe is held at tilts from -20 to 20 deg (in-plane and
out-plane, each probe), pressed to f_d and read without sensor noise. Writes ``friction.png``
(lateral/axial force ratio and the centre-of-pressure offset from the tip moment vs tilt, with
``tan(theta)`` and the sliding-friction law ``tan(theta - atan(mu) sign(theta))`` overlaid),
``friction.csv``, ``summary.json`` and ``report.md`` in ``--out``.

What the simulation does and why: the probe reaches every pose the same way, lifted, turned and
brought down along its own axis (hybrid control holds the orientation, and x and y through a stiff
position loop, 40 kN/m: ``sim.control.ControlConfig``). The tissue is
compliant (contact stiffness), so while the probe sinks the millimetres that carry f_d its contact
point slides along the surface, and kinetic friction, opposing the slide, leans the contact force
by atan(mu) back towards the probe axis. When the controller settles the probe is at rest and
static friction holds that last force: the settled ratio follows ``tan(theta - atan(mu))`` for
``|theta| > atan(mu)`` and changes sign inside the friction cone (the probe there ends stuck with
friction carrying part of the load). Off the axes the friction opposes the slip's direction, not
only its sign (``tests/sim/test_sensing.py``). Within a small angle of the normal the position
loop's compliance lets the contact stick instead of slide (where ``k tan(theta)`` times the
indentation stays below ``mu f_d``: about 0.6 deg at mu = 0.05 for the flat linear face), and the
lateral force there is the loop's spring force. Readings repeat exactly from run to run because
every one starts from the same state (contact manifolds flushed, joints reset).
"""

from __future__ import annotations

import csv
import json
import math
import os
import sys

import numpy as np
import torch

from rusopt_mobo.objectives import centre_of_pressure_m
from sim.cli import OneLineArgumentParser, fail, nonnegative_float, run_cli, seed_int
from sim.errors import ConfigError, MeasurementError
from sim.probes import PROBES, get_probe
from sim.scenes import PlanarPhantom
from sim.sensing import NOISELESS
from sim.simulator import ProbeSimulator
from sim.tissue import TissueContact
from studies.environment import environment_summary
from studies.force_objective import tip_torque_nm
from studies.errors import StudyError
from studies.progress import progress_bar
from studies.study_cli import prepare_out

PROG = "python -m studies.friction"
STUDY = "friction"
#: The sweep's own output files (besides summary.json and report.md), written in this order.
OUTPUTS = ("friction.csv", "friction.png")


def sweep(mus: list[float], tilts_deg: np.ndarray, probes: list[str], progress: bool = True) -> list[dict]:
    """Noise-free readings on the planar phantom for every (probe, mu, axis, tilt)."""
    rows = []
    total = len(mus) * len(probes) * 2 * len(tilts_deg)
    with progress_bar(total, "friction sweep", disable=not progress) as bar:
        for probe_name in probes:
            probe = get_probe(probe_name)
            for mu in mus:
                with ProbeSimulator(PlanarPhantom(tissue=TissueContact(friction=mu)), probe, noise=NOISELESS) as sim:
                    for axis in ("in-plane", "out-plane"):
                        for t in tilts_deg:
                            angles = (float(t), 0.0) if axis == "in-plane" else (0.0, float(t))
                            try:
                                r = sim.measure(*angles)
                            except MeasurementError as exc:
                                rows.append({"probe": probe_name, "friction": mu, "axis": axis, "tilt_deg": float(t), "failed": str(exc)})
                                bar.update(1)
                                continue
                            f, m = r.true_force_n, tip_torque_nm(r, probe)
                            lateral = f[0] if axis == "in-plane" else f[1]
                            cop = float(centre_of_pressure_m(torch.as_tensor([*f, *m], dtype=torch.double))[0 if axis == "in-plane" else 1])
                            rows.append(
                                {
                                    "probe": probe_name,
                                    "friction": mu,
                                    "axis": axis,
                                    "tilt_deg": float(t),
                                    "fx_n": f[0],
                                    "fy_n": f[1],
                                    "fz_n": f[2],
                                    "mx_tip_nm": m[0],
                                    "my_tip_nm": m[1],
                                    # Signed like the tilt: an in-plane tilt pushes the tissue towards -x.
                                    "lateral_over_axial": lateral / f[2] * (-1.0 if axis == "in-plane" else 1.0),
                                    "cop_offset_mm": cop * 1e3,
                                    "failed": "",
                                }
                            )
                            bar.update(1)
    return rows


def plot(rows: list[dict], mus: list[float], path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    probes = sorted({r["probe"] for r in rows})
    fig, axes = plt.subplots(2, 2 * len(probes), figsize=(5.0 * len(probes) * 2, 7.5), dpi=110, squeeze=False)
    t = np.linspace(-20, 20, 401)
    for pi, probe in enumerate(probes):
        for ai, axis in enumerate(("in-plane", "out-plane")):
            col = 2 * pi + ai
            top, bottom = axes[0, col], axes[1, col]
            top.plot(t, np.tan(np.radians(t)), color="k", lw=1, ls="--", label="tan θ (no friction)")
            for k, mu in enumerate(mus):
                sel = [r for r in rows if r["probe"] == probe and r["axis"] == axis and r["friction"] == mu and not r["failed"]]
                x = [r["tilt_deg"] for r in sel]
                top.plot(x, [r["lateral_over_axial"] for r in sel], "o", ms=3, color=f"C{k}", label=f"μ = {mu:g}")
                if mu > 0:
                    law = np.tan(np.radians(t) - math.atan(mu) * np.sign(t))
                    top.plot(t, law, color=f"C{k}", lw=0.8, alpha=0.7)
                bottom.plot(x, [r["cop_offset_mm"] for r in sel], "o-", ms=3, lw=0.8, color=f"C{k}", label=f"μ = {mu:g}")
            top.set_title(f"{probe} probe, {axis} tilt", fontsize=10)
            top.set_xlabel("tilt from the normal (deg)")
            top.set_ylabel("lateral / axial force (signed as tilt)")
            top.axhline(0, color="grey", lw=0.5)
            bottom.set_xlabel("tilt from the normal (deg)")
            bottom.set_ylabel("centre of pressure from tip moment (mm)")
            bottom.axhline(0, color="grey", lw=0.5)
            top.legend(fontsize=7)
            bottom.legend(fontsize=7)
    fig.suptitle("Settled readings on the planar phantom, f_d = 5 N, no sensor noise (lines: tan(θ − atan μ · sign θ))", fontsize=11)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def main(argv=None) -> int:
    p = OneLineArgumentParser(prog=PROG, description="Plot lateral force and tip moments vs tilt for several friction coefficients.")
    p.add_argument("--out", default=os.path.join("results", "friction"), help="output directory (default: results/friction)")
    p.add_argument("--mu", nargs="+", type=nonnegative_float, default=[0.0, 0.05, 0.1, 0.2], help="friction coefficients (default: 0 0.05 0.1 0.2)")
    p.add_argument("--probe", nargs="+", choices=PROBES, default=list(PROBES), help="probes (default: both)")
    p.add_argument("--quick", action="store_true", help="coarser tilt grid")
    p.add_argument("--seed", type=seed_int, default=0, help="unused: the sweep is noise free and deterministic")
    p.add_argument("--json", action="store_true", help="print summary.json on stdout, no progress bar")
    args = p.parse_args(argv)
    for flag, values in (("--mu", args.mu), ("--probe", args.probe)):
        repeated = sorted({v for v in values if values.count(v) > 1})
        if repeated:  # the sweep ran twice and every row of friction.csv was there twice
            fail(PROG, f"{flag} {repeated[0]:g} is given more than once" if flag == "--mu" else f"{flag} {repeated[0]} is given more than once")
    for mu in args.mu:  # before --out and the progress bar, naming the flag
        try:
            TissueContact(friction=mu)
        except ConfigError as exc:
            fail(PROG, f"--mu {mu:g}: {exc}")
    try:
        # A 7 s sweep with no store to share; a sweep stopped before its summary left these files.
        prepare_out(args.out, STUDY, lock=False, outputs=OUTPUTS)
    except StudyError as exc:
        fail(PROG, str(exc))
    tilts = np.arange(-20, 20.1, 4.0 if args.quick else 1.0)
    rows = sweep(args.mu, tilts, args.probe, progress=not args.json)
    with open(os.path.join(args.out, OUTPUTS[0]), "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=sorted({k for r in rows for k in r}))
        w.writeheader()
        w.writerows(rows)
    plot(rows, args.mu, os.path.join(args.out, OUTPUTS[1]))
    summary = {"study": STUDY, "mu": args.mu, "probes": args.probe, "tilts_deg": tilts.tolist(), "law_rms_error": {}}
    for probe in args.probe:
        for mu in args.mu:
            sel = [r for r in rows if r["probe"] == probe and r["friction"] == mu and not r["failed"] and abs(r["tilt_deg"]) > math.degrees(math.atan(mu)) + 1]
            law = [math.tan(math.radians(r["tilt_deg"]) - math.atan(mu) * np.sign(r["tilt_deg"])) for r in sel]
            err = float(np.sqrt(np.mean([(r["lateral_over_axial"] - l) ** 2 for r, l in zip(sel, law)]))) if sel else None
            summary["law_rms_error"][f"{probe}/mu={mu:g}"] = err
    summary["failed"] = sum(1 for r in rows if r["failed"])
    summary.update(environment_summary())
    with open(os.path.join(args.out, "summary.json"), "w") as fh:
        json.dump(summary, fh, indent=2)
    with open(os.path.join(args.out, "report.md"), "w") as fh:
        why = __doc__.split("What the simulation does and why:")[1].strip()
        fh.write("# Friction sweep\n\nWhat the simulation does and why: " + why + "\n\n")
        fh.write("RMS deviation of the settled lateral/axial ratio from tan(theta - atan(mu) sign(theta)) outside the cone:\n\n")
        for k, v in summary["law_rms_error"].items():
            fh.write(f"- {k}: {'n/a' if v is None else f'{v:.4f}'}\n")
        fh.write("\n![friction](friction.png)\n")
    if args.json:
        print(json.dumps(summary))
    else:
        # What the other studies print: where the outputs are, and the one number per curve.
        for k, v in summary["law_rms_error"].items():
            print(f"{k}: RMS deviation from the friction-cone law {'n/a' if v is None else f'{v:.4f}'}")
        print(f"{len(rows)} readings ({summary['failed']} failed); outputs in {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(run_cli(PROG, main))
