r"""The exception hierarchy of ``rusopt_mobo``.

Every error the package raises on bad input is a :class:`RusoptError`, so a CLI can map the
whole family to a one-line message and exit code 2. Messages are one line and name the bad
value and what is allowed.

::

    RusoptError
    ├── InvalidArgumentError (ValueError)    bad argument to the loop or the objective registry
    ├── InvalidSearchSpaceError (ValueError) rotation or limits out of range
    ├── EvaluationFailed                     an objective could not produce a reading
    ├── DemonstrationError (ValueError)      a malformed expert-demonstrations file or record
    └── AcquisitionError (ValueError)        unknown or duplicate acquisition name
        └── PluginError                      a plug-in factory broke the contract
"""

from __future__ import annotations

from contextlib import contextmanager
from typing import Iterator, Sequence


class RusoptError(Exception):
    r"""Base class of every error raised by ``rusopt_mobo``."""


class InvalidArgumentError(RusoptError, ValueError):
    r"""A bad argument: a budget below one, an unknown recommendation or objective name."""


class InvalidSearchSpaceError(RusoptError, ValueError):
    r"""A search space with an unknown rotation or limits outside what is allowed."""


class EvaluationFailed(RusoptError):
    r"""Raised by an objective callable when a reading failed.

    Examples are a NaN from the sensor, lost contact or a probe through the surface. The BO loop
    records the failure with this message, counts it toward the budget and does not train on it.
    """


class DemonstrationError(RusoptError, ValueError):
    r"""A malformed expert-demonstrations file or record.

    The message is one line and names the file and the row (or the header) that is wrong: a
    missing column, a value that is not a finite number, an angle outside the search limits.
    """


class AcquisitionError(RusoptError, ValueError):
    r"""An unknown acquisition name, a refused registration or a rejected option."""


class PluginError(AcquisitionError):
    r"""An acquisition plug-in factory broke the contract.

    The message names the plug-in and what was wrong (what it raised or returned).
    """


def one_line(exc: BaseException) -> str:
    r"""``"TypeName: message"`` of an exception on one line, for wrapping it in a one-line error."""
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


@contextmanager
def keeping_partial_history(history: Sequence) -> Iterator[None]:
    r"""Attach the evaluations taken so far to any exception raised in the block.

    The loops run their iterations in this block, so an error mid-run (a plug-in that breaks, a
    fit that fails, a bug in an objective) does not lose what was measured: the exception's
    ``partial_history`` attribute is a tuple of the evaluations in ``history`` when it was
    raised, in order. The exception itself propagates unchanged; a ``KeyboardInterrupt`` carries
    them too, so that a CLI interrupted mid-run can print what it measured.
    """
    try:
        yield
    except (Exception, KeyboardInterrupt) as exc:
        try:
            exc.partial_history = tuple(history)
        except AttributeError:  # pragma: no cover - an exception type without a __dict__
            pass
        raise
