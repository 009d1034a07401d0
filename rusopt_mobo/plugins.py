r"""Loading acquisition plug-ins: a module that registers acquisitions when it is imported.

A plug-in is any Python module (importable by name, or a ``.py`` file) that calls
:func:`rusopt_mobo.register_acquisition` at import time, e.g. ``examples/qlognei_plugin.py``.
``studies.normalize --plugin MODULE`` and ``studies.pareto --plugin MODULE`` load it with
:func:`load_plugin` before the run.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import os
import sys
from types import ModuleType

from rusopt_mobo.acquisition import registrations_undone_on_error
from rusopt_mobo.errors import PluginError, one_line


def load_plugin(spec: str) -> ModuleType:
    r"""Import a plug-in module by dotted name or by the path of a ``.py`` file.

    A file is imported under its stem (``my_acq.py`` becomes module ``my_acq``), or, when that
    name is taken by another module (a plug-in file called ``json.py``), under the stem and a
    hash of its path, so the other module is left alone; a module that is already imported, by
    this spec or by the other kind (the file ``lab/acq.py`` after the module ``lab.acq``), is
    returned as is, so loading twice registers once.

    Args:
        spec: a module name (``mylab.acquisitions``) or a path ending in ``.py``.

    Returns:
        The imported module.

    Raises:
        PluginError: naming ``spec`` if it cannot be found or its import raises or calls
            ``sys.exit`` (the message gives the exception in one line); what the import had
            registered before it failed is unregistered, so a fixed plug-in loads again.
    """
    if not isinstance(spec, str) or not spec:
        raise PluginError(f"plug-in must be a module name or a .py path; got {spec!r}")
    with registrations_undone_on_error():
        return _import_plugin(spec)


def _import_plugin(spec: str) -> ModuleType:
    """:func:`load_plugin`'s import, whose failure the caller undoes the registrations of."""
    try:
        if spec.endswith(".py"):
            if not os.path.isfile(spec):
                raise PluginError(f"plug-in {spec!r}: no such file")
            path = os.path.abspath(spec)
            # Loaded before under another name (a dotted module name, or a path through a
            # symlink): importing it again would register its acquisitions twice.
            loaded = _loaded_from(path)
            if loaded is not None:
                return loaded
            name = os.path.splitext(os.path.basename(spec))[0]
            loaded = sys.modules.get(name)
            if loaded is not None and getattr(loaded, "__file__", None) != path:
                # The stem names another module (json.py, a second plug-in's utils.py): keep
                # that one and import the file under a name of its own.
                name = f"{name}__plugin_{hashlib.sha1(path.encode()).hexdigest()[:10]}"
                loaded = sys.modules.get(name)
            if loaded is not None:
                return loaded
            file_spec = importlib.util.spec_from_file_location(name, path)
            if file_spec is None or file_spec.loader is None:
                raise PluginError(f"plug-in {spec!r}: not an importable Python file")
            module = importlib.util.module_from_spec(file_spec)
            sys.modules[name] = module
            try:
                file_spec.loader.exec_module(module)
            except BaseException:
                del sys.modules[name]
                raise
            return module
        if os.sep in spec or (os.altsep and os.altsep in spec) or os.path.isfile(spec):
            # A path, but not to a .py file: as a module name it would read "not found".
            raise PluginError(f"plug-in {spec!r} is a path but not a .py file; give a module name or a path ending in .py")
        if spec not in sys.modules:
            found = importlib.util.find_spec(spec)
            loaded = _loaded_from(found.origin) if found is not None and found.origin else None
            if loaded is not None:  # the same file, loaded before by its path
                return loaded
        return importlib.import_module(spec)
    except PluginError:
        raise
    except ModuleNotFoundError as exc:
        if exc.name == spec or (exc.name and spec.startswith(exc.name + ".")):
            raise PluginError(
                f"plug-in {spec!r} not found (is its directory on PYTHONPATH?)"
            ) from None
        raise PluginError(f"plug-in {spec!r} failed to import: {one_line(exc)}") from exc
    # SystemExit too: a plug-in that calls sys.exit on import would otherwise end a study with
    # the plug-in's exit code (0 reads as success) and no result.
    except (Exception, SystemExit) as exc:
        raise PluginError(f"plug-in {spec!r} failed to import: {one_line(exc)}") from exc


def plugin_digest(module: ModuleType) -> str | None:
    """SHA-256 of a loaded plug-in's source file, or ``None`` for a module without one.

    A results store keys a run by its configuration; a plug-in named by its module or path alone
    would let a store hand back the runs of the plug-in's earlier code after an edit. Only the
    module's own file is hashed (not the modules it imports).
    """
    file = getattr(module, "__file__", None)
    if not isinstance(file, str) or not os.path.isfile(file):
        return None
    with open(file, "rb") as stream:
        return hashlib.sha256(stream.read()).hexdigest()


def _loaded_from(path: str) -> ModuleType | None:
    """The imported module whose file is ``path`` (after resolving symlinks), if there is one."""
    target = os.path.realpath(path)
    for module in list(sys.modules.values()):
        file = getattr(module, "__file__", None)
        if isinstance(file, str) and os.path.realpath(file) == target:
            return module
    return None
