"""Runnable studies (``python -m studies.<name>``): compose ``sim`` and ``rusopt_mobo``, own the
command lines, plots and reports."""

# First: a Ctrl-C while ``python -m studies.X`` imports is one line, not a traceback (sim/__init__.py).
import sim  # noqa: F401

del sim  # the import is for its side effect
