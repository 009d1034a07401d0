"""Benchmark: ms per synthetic image and per confidence map, with plain scipy spsolve in the same run.

    python benchmarks/imaging_speed.py [--repeats 3] [--json]

At 128 lines x 256 samples on the bladder phantom (linear and convex probes), over 11 poses
(in-plane and out-plane tilts in [-10, 10] deg, geometry poses), after the scene, ray engines and
speckle field are built (steady state):

* ``image``: one B-mode render (contact test, ray casting of 5 slice planes, speckle, blur, TGC,
  log compression);
* ``confidence``: the random-walk map of that image by each solver, full resolution and
  downsampled by 2 (the default of ``ImageQuality``). The baseline is plain
  ``scipy.sparse.linalg.spsolve`` (SuperLU, its default COLAMD ordering) on the same system at the
  same resolution; the ratio is ours / baseline (below 1: faster).
* ``target``: image + confidence (default solver, downsample 2) against the 40 ms target.

BLAS runs on one thread (the machine has two cores and runs other jobs). Each time is reported as
wall clock and as the process's CPU time (``time.process_time``): under load the wall clock also
counts the time other jobs hold the cores; the CPU time is close to the cost on an idle core.
Numbers are for this machine only; compare ratios, not milliseconds, across machines. Not a test:
nothing here asserts.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402


from imaging.confidence import ConfidenceMap  # noqa: E402
from imaging.quality import DEFAULT_DOWNSAMPLE, ImageQuality  # noqa: E402
from sim.probes import get_probe  # noqa: E402
from sim.scenes import PlanarPhantom  # noqa: E402

POSES = [(a, 0.0) for a in (-10.0, -5.0, 0.0, 5.0, 10.0)] + [(0.0, a) for a in (-10.0, -5.0, 3.0, 6.0, 10.0, 15.0)]


def _ms(fn, repeats: int) -> tuple[float, float]:
    """``(wall ms, CPU ms)`` of ``fn``, each the least of ``repeats`` runs (the least disturbed)."""
    wall, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall.append((time.perf_counter() - t0) * 1e3)
        cpu.append((time.process_time() - c0) * 1e3)
    return min(wall), min(cpu)


def bench_probe(name: str, repeats: int, amg: bool) -> dict:
    scene = PlanarPhantom()
    q = ImageQuality(scene, get_probe(name), seed=0)
    poses = [q.pose_at(*a) for a in POSES]
    q.renderer.render(poses[0])  # warm-up
    image_ms, image_cpu, images = [], [], []
    for p in poses:
        w, c = _ms(lambda: q.renderer.render(p), repeats)
        image_ms.append(w)
        image_cpu.append(c)
        images.append(q.renderer.render(p))
    solvers = ["banded", "superlu_mmd", "spsolve"] + (["amg"] if amg else [])
    conf: dict[str, float] = {}
    conf_cpu: dict[str, float] = {}
    for ds in (1, DEFAULT_DOWNSAMPLE):
        for s in solvers:
            cm = ConfidenceMap(solver=s, downsample=ds)
            reps = 1 if s == "amg" else repeats
            ms = [_ms(lambda: cm(im.image, im.contact.coupled_fraction), reps) for im in images]
            conf[f"{s}@{ds}"] = statistics.median(m[0] for m in ms)
            conf_cpu[f"{s}@{ds}"] = statistics.median(m[1] for m in ms)
    out = {
        "probe": name,
        "shape": list(images[0].shape),
        "image_ms": statistics.median(image_ms),
        "image_cpu_ms": statistics.median(image_cpu),
        "confidence_ms": conf,
        "confidence_cpu_ms": conf_cpu,
        "ratio_vs_spsolve": {k: conf[k] / conf[f"spsolve@{k.split('@')[1]}"] for k in conf if not k.startswith("spsolve")},
        "cpu_ratio_vs_spsolve": {k: conf_cpu[k] / conf_cpu[f"spsolve@{k.split('@')[1]}"] for k in conf if not k.startswith("spsolve")},
    }
    out["image_plus_confidence_ms"] = out["image_ms"] + conf[f"banded@{DEFAULT_DOWNSAMPLE}"]
    out["image_plus_confidence_cpu_ms"] = out["image_cpu_ms"] + conf_cpu[f"banded@{DEFAULT_DOWNSAMPLE}"]
    out["image_plus_confidence_full_res_ms"] = out["image_ms"] + conf["banded@1"]
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=3, help="timed repeats per pose (the fastest is kept; default 3)")
    p.add_argument("--no-amg", action="store_true", help="skip pyamg (its setup is slow on these systems)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    args = p.parse_args()
    rows = [bench_probe(n, args.repeats, not args.no_amg) for n in ("linear", "convex")]
    if args.json:
        print(json.dumps(rows))
        return
    for r in rows:
        print(f"{r['probe']} probe, image {r['shape'][1]} lines x {r['shape'][0]} samples, median over {len(POSES)} poses:")
        print(f"  image: {r['image_ms']:.1f} ms wall, {r['image_cpu_ms']:.1f} ms CPU")
        for k, v in r["confidence_ms"].items():
            ratio, cpu_ratio = r["ratio_vs_spsolve"].get(k), r["cpu_ratio_vs_spsolve"].get(k)
            tail = f"   ratio to spsolve {ratio:.3f} wall, {cpu_ratio:.3f} CPU" if ratio is not None else "   (baseline)"
            print(f"  confidence {k:>16}: {v:8.1f} ms wall, {r['confidence_cpu_ms'][k]:8.1f} ms CPU" + tail)
        print(
            f"  image + confidence (banded, downsample {DEFAULT_DOWNSAMPLE}): {r['image_plus_confidence_ms']:.1f} ms wall, "
            f"{r['image_plus_confidence_cpu_ms']:.1f} ms CPU (target <= 40 ms); at full resolution {r['image_plus_confidence_full_res_ms']:.1f} ms wall"
        )


if __name__ == "__main__":
    main()
