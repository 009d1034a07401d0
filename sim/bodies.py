"""Human bodies from anny phenotypes, lying supine on a table, cached on disk.

:func:`load_body` turns a :class:`~sim.phenotypes.Phenotype` into a :class:`Body`: anny's
full-body mesh in its rest pose (27 420 triangles, watertight, Loop-subdivided twice to 438 720
triangles: :data:`SUBDIVISIONS`), turned supine
(face up, skin facing world ``+z``) onto a table, with the skeleton's joint positions (the
landmarks :mod:`sim.regions` places the scanning regions by) and anny's anthropometry (height,
waist, mass, BMI).

World frame of a body (metres): the table top is ``z = 0`` and the body's lowest point rests on
it; ``x`` runs along the body, from the feet towards the head, with ``x = 0`` at the midpoint of
the two hip joints (the femoral heads, about the level of the pubic symphysis); ``y = 0`` is the
body's midline (sagittal plane), the patient's left at ``y < 0``. The nominal probe frame there
(:data:`sim.frames.R_NOMINAL`) points the probe straight down with the array along the body
(a longitudinal, sagittal scan): in-plane rotation tilts the probe towards the head or the feet,
out-plane rotation towards the patient's sides.

Caching: the first anny use in a fresh environment builds anny's model data (about a minute on
two cores; anny caches it under ``$ANNY_CACHE_DIR``, default ``~/.cache/anny``); then a body takes
about a second to generate and is stored as ``.npz`` under :func:`cache_dir`
(``$RUSOPT_MOBO_CACHE_DIR/bodies``, default ``~/.cache/rusopt_mobo/bodies``), keyed by the
phenotype, the anny version and this module's layout version, so later loads take milliseconds and
do not import anny. Generation is deterministic (the same phenotype gives the same arrays; a test
checks it against a fresh generation). Writes are atomic, so parallel workers may share a cache.

Example::

    from sim.bodies import body_scene
    scene = body_scene("H1", region="suprapubic")            # a sim.scenes.Scene
    scene = body_scene("H1", phenotype={"weight": 0.8})       # H1, heavier
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import tempfile
import warnings
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Mapping

import numpy as np
import trimesh

from sim.errors import BodyError
from sim.phenotypes import PHENOTYPE_KEYS, Phenotype, named_phenotype

#: Bump when the stored arrays or the placement change; old cache files are then ignored.
CACHE_LAYOUT = 3
#: Loop subdivisions applied to anny's mesh. Its abdomen triangles are about 17 mm across and meet
#: at the midline in a crease of +/- 8.5 deg (H1), larger than the errors being measured; two Loop
#: subdivisions (27 420 -> 438 720 triangles) smooth the skin to its limit surface and leave
#: +/- 1.6 deg there (measured by rays either side of the midline).
SUBDIVISIONS = 2
#: Environment variable that overrides the cache root.
CACHE_ENV = "RUSOPT_MOBO_CACHE_DIR"
#: anny's skeleton joints kept as landmarks (bone heads in the rest pose).
LANDMARK_BONES: tuple[str, ...] = (
    "root",
    "upperleg01.L",
    "upperleg01.R",
    "spine05",
    "spine04",
    "spine03",
    "spine02",
    "spine01",
    "neck01",
    "clavicle.L",
    "clavicle.R",
    "shoulder01.L",
    "shoulder01.R",
)
#: Rotation from anny's frame (``z`` up the body, ``-y`` out of its front, ``+x`` its left) to the
#: supine world frame: front to ``+z``, head to ``+x``, the patient's left to ``-y``.
R_SUPINE = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
#: Table top height (world ``z``) and table size (along the body, across it, thickness), metres.
TABLE_TOP_Z_M = 0.0
TABLE_SIZE_M = (2.2, 0.8, 0.05)


@dataclass(frozen=True)
class Body:
    """A body lying supine on the table (world frame of the module docstring).

    Attributes:
        name: ``"H0"``, ``"H1"``, ``"H2"`` or ``"custom"``.
        phenotype: the anny phenotype it was generated from.
        mesh: the skin, a watertight triangle mesh, world coordinates, metres.
        landmarks_m: ``{bone: (3,)}`` skeleton joint positions, world coordinates, metres.
        anthropometry: anny's measurements: ``height_m``, ``waist_circumference_m``,
            ``volume_m3``, ``mass_kg``, ``bmi``.
        cache_path: the ``.npz`` file the body was loaded from or stored to.
    """

    name: str
    phenotype: Phenotype
    mesh: trimesh.Trimesh
    landmarks_m: dict[str, np.ndarray]
    anthropometry: dict[str, float]
    cache_path: Path | None = field(default=None, compare=False)

    @functools.cached_property
    def ray_engine(self):
        """A trimesh ray intersector on :attr:`mesh`, built once (Embree takes a second on it)."""
        from sim.rays import ray_intersector

        return ray_intersector(self.mesh)

    def landmark(self, bone: str) -> np.ndarray:
        """``(3,)`` world position of a skeleton joint, metres."""
        return self.landmarks_m[bone].copy()

    def describe(self) -> dict:
        """JSON-ready summary (phenotype, anthropometry, rounded)."""
        return {
            "body": self.name,
            "phenotype": self.phenotype.as_dict(),
            "anthropometry": {k: round(v, 4) for k, v in self.anthropometry.items()},
        }


def cache_dir() -> Path:
    """The body cache: ``$RUSOPT_MOBO_CACHE_DIR/bodies``, default ``~/.cache/rusopt_mobo/bodies``."""
    root = os.environ.get(CACHE_ENV)
    base = Path(root) if root else Path.home() / ".cache" / "rusopt_mobo"
    return base / "bodies"


def _anny_version() -> str:
    try:
        return metadata.version("anny")
    except metadata.PackageNotFoundError:
        return "missing"


def cache_key(phenotype: Phenotype) -> str:
    """The cache file stem of a phenotype: a hash of its values, anny's version and the layout."""
    spec = {
        "phenotype": {k: round(v, 9) for k, v in phenotype.as_dict().items()},
        "anny": _anny_version(),
        "layout": CACHE_LAYOUT,
        "subdivisions": SUBDIVISIONS,
    }
    return hashlib.sha256(json.dumps(spec, sort_keys=True).encode()).hexdigest()[:24]


def load_body(name: str = "H0", phenotype: Mapping[str, float] | None = None, *, use_cache: bool = True) -> Body:
    """A body by name, with optional phenotype overrides, from the cache or freshly generated.

    Args:
        name: a named body (:data:`sim.phenotypes.NAMED_BODIES`) whose phenotype is the base.
        phenotype: ``{key: value}`` overrides of the named body's values (keys of
            :data:`sim.phenotypes.PHENOTYPE_KEYS`, values in ``[0, 1]``); with any override the
            body is called ``"custom"``.
        use_cache: read and write the on-disk cache (``False`` always generates, writes nothing).

    Raises:
        BodyError: unknown name or phenotype key, a value out of range, anny not installed, a
            cache folder that cannot be made or written (checked before anything is generated),
            anny's model data unreadable.

    Warns:
        BodyCacheWarning: the generated body could not be written (it is returned uncached).
    """
    base = named_phenotype(name)
    pheno = base.with_overrides(phenotype)
    label = name if pheno == base else "custom"
    path = cache_dir() / f"{cache_key(pheno)}.npz"
    if use_cache and path.is_file():
        try:
            return _read(path, label, pheno)
        except (OSError, KeyError, ValueError):  # a truncated or stale file: regenerate it
            pass
    if use_cache:
        _check_cache_dir(path.parent)  # before the generation, so a bad folder costs nothing
    vertices, faces, landmarks, anthro = generate_anny_arrays(pheno)
    vertices, faces = trimesh.remesh.subdivide_loop(vertices, faces, iterations=SUBDIVISIONS)
    vertices, landmarks = place_supine(vertices, landmarks)
    stored = None
    if use_cache:
        try:
            _write(path, vertices, faces, landmarks, anthro, pheno)
            stored = path
        except OSError as exc:  # a full disk: the generated body is still used, only not kept
            warnings.warn(f"the body was generated but not cached ({exc})", BodyCacheWarning, stacklevel=2)
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    return Body(label, pheno, mesh, landmarks, anthro, stored)


class BodyCacheWarning(UserWarning):
    """A generated body could not be written to the cache (it is used all the same)."""


def _check_cache_dir(folder: Path) -> None:
    """Refuse a body cache folder that cannot be made or written (raises :class:`BodyError`)."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BodyError(f"the body cache {str(folder)!r} cannot be made ({exc.strerror or exc}); set {CACHE_ENV} to a writable folder") from None
    if not os.access(folder, os.W_OK | os.X_OK):
        raise BodyError(f"the body cache {str(folder)!r} is not writable; set {CACHE_ENV} to a writable folder")


def generate_anny_arrays(phenotype: Phenotype) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray], dict[str, float]]:
    """Run anny: the rest-pose mesh, joints and anthropometry of a phenotype, in anny's frame.

    Returns:
        ``(vertices (V, 3) float64 m, faces (F, 3) int64, {bone: (3,)}, anthropometry)``.

    Raises:
        BodyError: anny is not installed, or cannot read or write its model data.
    """
    from sim.engine import _silenced_fds  # anny's Warp back end prints its banner on stdout

    try:
        with _silenced_fds():
            import anny
            import torch

            model = _anny_model()
            # One intra-op thread: torch's reductions then sum in one order, so a body is the same
            # to the last bit whichever process (a study sets 1 thread, pytest keeps many) made it.
            threads = torch.get_num_threads()
            torch.set_num_threads(1)
            try:
                with torch.no_grad():
                    out = model(phenotype_kwargs={k: float(v) for k, v in phenotype.as_dict().items()})
                    anthro = anny.Anthropometry(model)(out["rest_vertices"])
            finally:
                torch.set_num_threads(threads)
    except ImportError as exc:
        raise BodyError(f"generating a body needs anny (pip install anny): {exc}") from None
    except OSError as exc:  # anny's model data: downloaded to and read from its own cache
        where = os.environ.get("ANNY_CACHE_DIR") or "~/.cache/anny"
        raise BodyError(f"anny could not read or write its model data under {where!r} ({exc}); set ANNY_CACHE_DIR to a writable folder") from None
    vertices = out["rest_vertices"][0].detach().cpu().numpy().astype(np.float64)
    faces = model.get_triangular_faces().detach().cpu().numpy().astype(np.int64)
    heads = out["rest_bone_heads"][0].detach().cpu().numpy().astype(np.float64)
    labels = list(model.bone_labels)
    landmarks = {b: heads[labels.index(b)].copy() for b in LANDMARK_BONES}
    names = {"height": "height_m", "waist_circumference": "waist_circumference_m", "volume": "volume_m3", "mass": "mass_kg", "bmi": "bmi"}
    anthropometry = {names[k]: float(v.reshape(-1)[0]) for k, v in anthro.items() if k in names}
    return vertices, faces, landmarks, anthropometry


_MODEL = None


def _anny_model():
    """anny's full-body model in double precision, built once per process."""
    global _MODEL
    if _MODEL is None:
        import anny
        import torch

        _MODEL = anny.Anny().to(torch.float64)
    return _MODEL


def place_supine(vertices: np.ndarray, landmarks: dict[str, np.ndarray]) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Turn an upright anny body supine onto the table (the module docstring's world frame).

    Args:
        vertices: ``(V, 3)`` vertices in anny's frame, metres.
        landmarks: ``{bone: (3,)}`` joints in anny's frame.

    Returns:
        ``(vertices, landmarks)`` in the world frame.
    """
    v = vertices @ R_SUPINE.T
    lm = {k: R_SUPINE @ p for k, p in landmarks.items()}
    hips = 0.5 * (lm["upperleg01.L"] + lm["upperleg01.R"])
    shift = np.array([-hips[0], 0.0, TABLE_TOP_Z_M - v[:, 2].min()])
    return v + shift, {k: p + shift for k, p in lm.items()}


def table_mesh(body: Body) -> trimesh.Trimesh:
    """The table under a body, a box whose top face is ``z = TABLE_TOP_Z_M`` (world, metres)."""
    lo, hi = body.mesh.bounds
    box = trimesh.creation.box(extents=TABLE_SIZE_M)
    box.apply_translation((0.5 * (lo[0] + hi[0]), 0.0, TABLE_TOP_Z_M - TABLE_SIZE_M[2] / 2))
    return box


def _write(path: Path, vertices, faces, landmarks, anthro, pheno: Phenotype) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".npz.tmp")
    os.close(fd)
    try:
        with open(tmp, "wb") as fh:
            np.savez(
                fh,
                vertices=vertices,
                faces=faces.astype(np.int32),
                landmark_names=np.array(list(landmarks)),
                landmarks=np.array([landmarks[k] for k in landmarks]),
                anthropometry=json.dumps(anthro),
                phenotype=json.dumps(pheno.as_dict()),
            )
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def _read(path: Path, label: str, pheno: Phenotype) -> Body:
    with np.load(path, allow_pickle=False) as z:
        stored = json.loads(str(z["phenotype"]))
        if [stored[k] for k in PHENOTYPE_KEYS] != [getattr(pheno, k) for k in PHENOTYPE_KEYS]:
            raise ValueError("cache entry belongs to another phenotype")
        mesh = trimesh.Trimesh(np.array(z["vertices"]), np.array(z["faces"], dtype=np.int64), process=False)
        landmarks = {str(k): np.array(p) for k, p in zip(z["landmark_names"], z["landmarks"])}
        anthro = json.loads(str(z["anthropometry"]))
    return Body(label, pheno, mesh, landmarks, anthro, path)


def body_scene(name: str = "H0", region: str = "suprapubic", phenotype: Mapping[str, float] | None = None, **kwargs):
    """A scene on a body: the clean entry point for studies (``studies.reproduce_paper``).

    Args:
        name: ``"H0"``, ``"H1"`` or ``"H2"`` (:data:`sim.phenotypes.NAMED_BODIES`).
        region: a scanning region of :data:`sim.regions.REGIONS` (``"suprapubic"``,
            ``"left-lower-quadrant"``, ``"right-lower-quadrant"``, ``"ribs"``).
        phenotype: overrides of the named body's phenotype values.
        **kwargs: passed to :class:`sim.body_scene.BodyScene` (``tissue``, ``align``,
            ``collision``, ``ground_truth``, ``point_m``).

    Returns:
        A :class:`sim.body_scene.BodyScene` (a :class:`sim.scenes.Scene`).

    Raises:
        BodyError: unknown body, region or phenotype key, a bad value, a point off the body.
    """
    from sim.body_scene import BodyScene

    return BodyScene(body=load_body(name, phenotype), region=region, **kwargs)
