"""What lies under a scene's skin: a background tissue and internal structures, by scene name.

``sim`` knows surfaces only; the imaging side keeps a registry from a scene's ``name``
(``"planar"``, ``"tilted"``, ``"rough"``, ``"mesh"``, ...) to a function that builds its
:class:`Anatomy` from the scene's geometry (contact point, normal, landmarks). Registration refuses
duplicates, like the acquisition registry. A scene whose name has no entry is plain soft tissue
with speckle (:func:`soft_tissue_anatomy`), so every surface renders.

Example::

    @register_anatomy("my_scene")
    def my_anatomy(scene) -> Anatomy:
        frame = surface_frame(scene.contact_point_m, scene.true_normal())
        return Anatomy("my_scene", get_tissue("soft_tissue"), (structure("cyst", "urine", ellipsoid(frame, (0, 0, 0.03), (0.01,) * 3), target=True),))
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Callable

import numpy as np
import trimesh

from imaging.errors import AnatomyError
from imaging.structures import Structure
from imaging.tissues import Tissue, get_tissue

AnatomyFactory = Callable[[object], "Anatomy"]

_REGISTRY: dict[str, AnatomyFactory] = {}


@dataclass(frozen=True)
class Anatomy:
    """The tissues under a scene's surface.

    Attributes:
        name: layout name (``"bladder_phantom"``, ``"soft_tissue"`` ...).
        background: the tissue that fills everything under the skin outside the structures.
        structures: internal structures, in painting order: where two overlap, the later wins.
        coupling: what fills the gap between the probe face and the skin (gel).
    """

    name: str
    background: Tissue
    structures: tuple[Structure, ...] = ()
    coupling: Tissue | None = None

    def __post_init__(self) -> None:
        names = [s.name for s in self.structures]
        if len(set(names)) != len(names):
            raise AnatomyError(f"anatomy {self.name!r}: structure names must be unique, got {names}")
        if self.coupling is None:
            object.__setattr__(self, "coupling", get_tissue("gel"))

    @property
    def has_target(self) -> bool:
        """Whether a structure is marked as the imaging target."""
        return any(s.target for s in self.structures)

    @property
    def tissues(self) -> tuple[Tissue, ...]:
        """Medium table of the renderer: ``(coupling, background, structure 0, structure 1, ...)``."""
        return (self.coupling, self.background) + tuple(s.tissue for s in self.structures)

    def combined_mesh(self) -> tuple[trimesh.Trimesh | None, np.ndarray]:
        """All structure meshes as one mesh and the structure index of each face (``(F,)`` int)."""
        if not self.structures:
            return None, np.zeros(0, dtype=int)
        meshes = [s.mesh for s in self.structures]
        owner = np.concatenate([np.full(len(m.faces), k, dtype=int) for k, m in enumerate(meshes)])
        return trimesh.util.concatenate(meshes), owner


def soft_tissue_anatomy(scene: object) -> Anatomy:
    """Plain soft tissue (the phantom material) with speckle and no structures."""
    return Anatomy("soft_tissue", get_tissue("soft_tissue"))


def register_anatomy(scene_name: str) -> Callable[[AnatomyFactory], AnatomyFactory]:
    """Decorator registering ``factory(scene) -> Anatomy`` for scenes called ``scene_name``.

    Raises:
        AnatomyError: ``scene_name`` already has a factory.
    """

    def decorate(factory: AnatomyFactory) -> AnatomyFactory:
        # The built-ins first, so a plug-in's duplicate of one is refused here: registered before
        # them, it made every later anatomy_for raise when the built-ins loaded.
        _load_builtins()
        if scene_name in _REGISTRY:
            raise AnatomyError(f"scene name {scene_name!r} already has an anatomy ({_REGISTRY[scene_name].__name__}); unregister it first")
        _REGISTRY[scene_name] = factory
        return factory

    return decorate


def unregister_anatomy(scene_name: str) -> None:
    """Remove the factory of ``scene_name`` (plug-ins and tests)."""
    _REGISTRY.pop(scene_name, None)


def registered_anatomies() -> list[str]:
    """Scene names that have an anatomy factory."""
    _load_builtins()
    return sorted(_REGISTRY)


def anatomy_for(scene: object) -> Anatomy:
    """The anatomy of ``scene``: its registered factory's, else :func:`soft_tissue_anatomy`."""
    _load_builtins()
    factory = _REGISTRY.get(getattr(scene, "name", ""), soft_tissue_anatomy)
    return factory(scene)


def _load_builtins() -> None:
    # Imported for their registrations only.
    importlib.import_module("imaging.bladder_phantom")
    try:
        importlib.import_module("imaging.body_anatomy")  # needs sim.bodies
    except ImportError:
        pass
