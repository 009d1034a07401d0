"""Tests of rusopt_mobo/plugins.py: loading plug-in modules by name or by file."""

import sys
import textwrap

import pytest

from rusopt_mobo import (
    PluginError,
    available_acquisitions,
    get_acquisition_factory,
    load_plugin,
    plugin_digest,
    unregister_acquisition,
)

PLUGIN = textwrap.dedent(
    """
    from botorch.acquisition import PosteriorMean
    from rusopt_mobo import register_acquisition

    def greedy(model, train_X, train_Y, bounds):
        return PosteriorMean(model)

    register_acquisition("{name}", greedy)
    """
)


@pytest.fixture
def plugin_dir(tmp_path, monkeypatch):
    """A directory on sys.path; registrations and imported modules are undone afterwards."""
    monkeypatch.syspath_prepend(str(tmp_path))
    before = set(sys.modules)
    names = set(available_acquisitions())
    yield tmp_path
    for name in set(available_acquisitions()) - names:
        unregister_acquisition(name)
    for module in set(sys.modules) - before:
        del sys.modules[module]


def test_load_by_module_name_registers(plugin_dir):
    (plugin_dir / "lab_greedy.py").write_text(PLUGIN.format(name="lab_greedy"))
    module = load_plugin("lab_greedy")
    assert get_acquisition_factory("lab_greedy") is module.greedy
    assert load_plugin("lab_greedy") is module  # a second load registers nothing twice


@pytest.mark.parametrize("first", ["name", "path", "symlink"])
def test_one_file_loaded_by_name_and_by_path_registers_once(plugin_dir, first):
    package = plugin_dir / "lab_pkg"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "acq.py").write_text(PLUGIN.format(name="lab_once"))
    (plugin_dir / "link.py").symlink_to(package / "acq.py")
    specs = {"name": "lab_pkg.acq", "path": str(package / "acq.py"), "symlink": str(plugin_dir / "link.py")}
    module = load_plugin(specs[first])
    # Before: the second load imported the file again and its registration was refused.
    for spec in specs.values():
        assert load_plugin(spec) is module
    assert get_acquisition_factory("lab_once") is module.greedy


def test_load_by_file_path(plugin_dir):
    path = plugin_dir / "sub" / "by_path.py"
    path.parent.mkdir()
    path.write_text(PLUGIN.format(name="by_path"))
    module = load_plugin(str(path))
    assert module.__name__ == "by_path" and "by_path" in available_acquisitions()
    assert load_plugin(str(path)) is module


def test_a_plugin_file_named_like_a_module_leaves_that_module_alone(plugin_dir):
    import json

    path = plugin_dir / "json.py"
    path.write_text(PLUGIN.format(name="json_named"))
    module = load_plugin(str(path))
    assert sys.modules["json"] is json and json.dumps([1]) == "[1]"
    assert module is not json and module.__name__.startswith("json__plugin_")
    assert "json_named" in available_acquisitions()
    assert load_plugin(str(path)) is module  # still registers once


def test_a_path_that_is_not_a_py_file_is_named_as_such(plugin_dir, monkeypatch):
    monkeypatch.chdir(plugin_dir)
    text_file = plugin_dir / "plug.txt"
    text_file.write_text(PLUGIN.format(name="txt_named"))
    for spec in (str(text_file), "plug.txt", "somewhere/acq"):  # an existing file, relative too
        with pytest.raises(PluginError, match=r"is a path but not a \.py file; give a module name or a path ending in \.py"):
            load_plugin(spec)
    assert "txt_named" not in available_acquisitions()


@pytest.mark.parametrize(
    "source, spec, message",
    [
        (None, "no_such_plugin", r"plug-in 'no_such_plugin' not found"),
        (None, "missing_dir/nothing.py", r"plug-in 'missing_dir/nothing.py': no such file"),
        ("raise RuntimeError('no GPU\\nhere')", "crashes",
         r"plug-in 'crashes' failed to import: RuntimeError: no GPU here"),
        ("import not_installed_dependency", "needs_dep",
         r"plug-in 'needs_dep' failed to import: ModuleNotFoundError: .*not_installed_dep"),
        ("from rusopt_mobo import register_acquisition as r\nr('ei', lambda *a: None)", "clash",
         r"plug-in 'clash' failed to import: AcquisitionError: acquisition 'ei' is already"),
        # sys.exit(0) on import must not pass for success (a CLI would have ended with exit 0).
        ("import sys\nsys.exit(0)", "exits", r"plug-in 'exits' failed to import: SystemExit: 0$"),
    ],
)
def test_broken_plugins_are_named_in_one_line(plugin_dir, source, spec, message):
    if source is not None:
        (plugin_dir / f"{spec}.py").write_text(source)
    with pytest.raises(PluginError, match=message) as info:
        load_plugin(spec)
    assert "\n" not in str(info.value)
    assert spec not in sys.modules


@pytest.mark.parametrize("spec", ["half_done", "half_done.py"])
def test_a_plugin_whose_import_fails_half_way_leaves_nothing_registered(plugin_dir, monkeypatch, spec):
    # It registers one name, then fails; fixed, it loads again (before: "already registered").
    source = PLUGIN.format(name="half_a") + "import not_installed_dependency\n"
    (plugin_dir / "half_done.py").write_text(source)
    monkeypatch.chdir(plugin_dir)
    with pytest.raises(PluginError, match="ModuleNotFoundError"):
        load_plugin(spec)
    assert "half_a" not in available_acquisitions()
    (plugin_dir / "half_done.py").write_text(source.replace("import not_installed_dependency\n", ""))
    load_plugin(spec)
    assert get_acquisition_factory("half_a").__name__ == "greedy"


def test_a_plugins_digest_is_its_source_files_and_changes_with_it(plugin_dir):
    import hashlib

    path = plugin_dir / "digested.py"
    path.write_text(PLUGIN.format(name="digested"))
    module = load_plugin(str(path))
    assert plugin_digest(module) == hashlib.sha256(path.read_bytes()).hexdigest()
    path.write_text(PLUGIN.format(name="digested") + "# edited\n")
    assert plugin_digest(module) == hashlib.sha256(path.read_bytes()).hexdigest()
    assert plugin_digest(sys) is None  # a built-in module has no file
