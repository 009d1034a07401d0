"""The same surface in three files: does a reading depend on how the mesh was written?

``python benchmarks/face_order.py`` writes one icosphere (radius 150 mm, 5120 faces) as an STL,
as an STL with its faces shuffled and as an OBJ (whose text rounds the coordinates), loads each
through ``sim.measure``'s own scene flags (``--surface mesh --point 0 0 0.15``, the default
footprint collision), and reads the linear probe noise free at every degree of in-plane tilt
in [-20, 20], frictionless and with the default friction. It prints the largest difference in
``f_x`` between the first file and each other one, and at how many poses it exceeds 0.01 N.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
import trimesh

from sim.cli import scene_from_args, simulator_from_args
from sim.measure import build_parser
from studies.progress import progress_bar


def write_files(folder: Path, seed: int = 0) -> dict[str, Path]:
    """The icosphere as ``stl``, ``shuffled stl`` and ``obj`` files in ``folder``."""
    sphere = trimesh.creation.icosphere(subdivisions=4, radius=0.15)
    order = np.random.default_rng(seed).permutation(len(sphere.faces))
    shuffled = trimesh.Trimesh(sphere.vertices, sphere.faces[order], process=False)
    files = {"stl": folder / "sphere.stl", "shuffled stl": folder / "shuffled.stl", "obj": folder / "sphere.obj"}
    sphere.export(files["stl"])
    shuffled.export(files["shuffled stl"])
    sphere.export(files["obj"])
    return files


def sweep(path: Path, angles: np.ndarray, friction: str | None, bar) -> np.ndarray:
    """``f_x`` (N) at each in-plane angle on the mesh file ``path``."""
    flags = ["--surface", "mesh", "--mesh", str(path), "--point", "0", "0", "0.15", "--noise-n", "0"]
    args = build_parser().parse_args(flags + ([] if friction is None else ["--friction", friction]))
    fx = []
    with simulator_from_args(args, scene_from_args(args), seed=0) as sim:
        for a in angles:
            fx.append(sim.measure(float(a), 0.0).true_force_n[0])
            bar.update()
    return np.array(fx)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--step-deg", type=float, default=1.0)
    args = p.parse_args()
    angles = np.arange(-20.0, 20.0 + 1e-9, args.step_deg)
    frictions = {"frictionless": "0", "default friction": None}
    with tempfile.TemporaryDirectory() as tmp:
        files = write_files(Path(tmp))
        with progress_bar(len(angles) * len(files) * len(frictions), "readings") as bar:
            results = {(f, name): sweep(path, angles, mu, bar) for f, mu in frictions.items() for name, path in files.items()}
    for f in frictions:
        first = results[(f, "stl")]
        for name in list(files)[1:]:
            d = np.abs(results[(f, name)] - first)
            print(f"{f:16s} stl vs {name:12s}: max |d f_x| {d.max():.4f} N; > 0.01 N at {int((d > 0.01).sum())} of {len(angles)} poses")


if __name__ == "__main__":
    main()
