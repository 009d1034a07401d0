"""sim/__init__.py: a Ctrl-C while a ``python -m`` command of the project imports is one line."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def _python(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=60)


@pytest.mark.parametrize("package", ["sim", "studies", "imaging"])
def test_an_interrupt_while_a_dash_m_command_imports_is_one_line_and_exit_130(package):
    # As `python -m studies.priors` sees it while its package is imported: argv[0] is "-m".
    code = (
        "import sys; sys.argv[0] = '-m'; sys.orig_argv = [sys.executable, '-m', 'studies.priors', '--quick']; "
        f"import {package}; raise KeyboardInterrupt"
    )
    proc = _python(code)
    assert proc.returncode == 130 and proc.stderr == "python -m studies.priors: interrupted\n", proc.stderr


def test_a_plain_import_leaves_the_interpreter_alone():
    proc = _python("import sys; hook = sys.excepthook; import sim, studies; print(sys.excepthook is hook); raise KeyboardInterrupt")
    assert proc.stdout == "True\n" and "Traceback" in proc.stderr  # Python's own handling
    proc = _python("import sys; sys.argv[0] = '-m'; import sim; raise ValueError('other errors keep their traceback')")
    assert proc.returncode == 1 and "Traceback" in proc.stderr and "ValueError: other errors" in proc.stderr
