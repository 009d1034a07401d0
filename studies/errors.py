"""Typed errors of the studies: bad study input and results-store problems.

Every study's CLI maps :class:`StudyError` (with :class:`sim.errors.SimError` and
:class:`rusopt_mobo.RusoptError`) to one line on stderr and exit code 2.
"""

from __future__ import annotations


class StudyError(Exception):
    """Base class of the studies' errors."""


class StudyConfigError(StudyError, ValueError):
    """A study was asked for something it cannot do (bad flag combination, unknown cell ...)."""


class StoreError(StudyError):
    """The results store cannot be used: unwritable, not a store, or from another protocol."""


class ExecutorError(StudyError):
    """The executor cannot run: unknown name, Ray not installed or not reachable."""


class PeerUnavailableError(StudyError):
    """A benchmark peer's library is not installed (``pip install 'rusopt_mobo[peers]'``)."""


class PlotError(StudyError):
    """A run's plot could not be drawn or written; the run's results are kept (``partial_record``)."""
