"""PyBullet, imported once and quietly.

PyBullet's C extension prints its build time on the process's stderr when it is first imported;
a command-line tool whose errors are one line on stderr cannot have that line before them, so
the import (and each connection, which prints ``argv[0]=`` on stdout) runs with file
descriptors 1 and 2 pointed at /dev/null.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import sys
from contextlib import contextmanager, redirect_stderr, redirect_stdout
from typing import TypeVar

import numpy as np

from sim.errors import ConfigError

_Owner = TypeVar("_Owner", bound="ClientOwner")

GRAVITY = np.array([0.0, 0.0, -9.81])
r"""World gravity, m/s^2 (z up)."""


def _flush_c_stdio() -> None:
    """``fflush(NULL)``: write out C stdio's buffers, where the C library has one to call."""
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError, TypeError):  # no process-wide C library handle (Windows)
        pass


@contextmanager
def _silenced_fds():
    """Point the process's stdout and stderr at /dev/null: C-level prints and Python's alike.

    Both levels, because a caller may have swapped ``sys.stdout`` for a buffer (an in-process CLI
    run under ``contextlib.redirect_stdout``): a Python ``print`` then bypasses file descriptor 1,
    and Warp's banner (anny's back end) landed in a ``--json`` record.
    """
    sys.stdout.flush()
    sys.stderr.flush()
    _flush_c_stdio()
    saved = [os.dup(1), os.dup(2)]
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        with open(os.devnull, "w") as sink, redirect_stdout(sink), redirect_stderr(sink):
            yield
    finally:
        # On a pipe C's stdout is block-buffered: PyBullet's "argv[0]=" sat in the buffer and came
        # out after fd 1 was restored, into --json output (hidden where PYTHONUNBUFFERED is set).
        _flush_c_stdio()
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, devnull):
            os.close(fd)


with _silenced_fds():
    import pybullet
    from pybullet_utils import bullet_client


def check_display(gui: bool) -> None:
    """Refuse ``gui`` on a Linux machine whose X display cannot be opened.

    PyBullet's GUI is an X11 window (under Wayland too, through XWayland's ``DISPLAY``). Without
    a display it does not raise: it exits the process with code 1 and nothing on stderr, or hangs
    in its connect, out of reach of SIGTERM's handler. So the display is opened here first, with
    libX11's own ``XOpenDisplay``, and closed again.

    Raises:
        ConfigError: ``gui`` and ``DISPLAY`` unset, libX11 missing, or the display not opening
            (a stale ``DISPLAY``, such as ssh without X forwarding).
    """
    if not gui or not sys.platform.startswith("linux"):
        return
    display = os.environ.get("DISPLAY")
    hint = "use --render DIR for PNG frames instead"
    if not display:
        raise ConfigError(f"--gui needs a display: DISPLAY is not set ({hint})")
    library = ctypes.util.find_library("X11")
    if library is None:
        raise ConfigError(f"--gui needs libX11, which is not installed ({hint})")
    x11 = ctypes.CDLL(library)
    x11.XOpenDisplay.restype = ctypes.c_void_p
    x11.XOpenDisplay.argtypes = [ctypes.c_char_p]
    x11.XCloseDisplay.argtypes = [ctypes.c_void_p]
    handle = x11.XOpenDisplay(display.encode())
    if not handle:
        raise ConfigError(f"--gui needs a display: DISPLAY={display!r} does not open, no X server answers there ({hint})")
    x11.XCloseDisplay(handle)


def connect(gui: bool = False):
    """A new PyBullet client (headless unless ``gui``), without the engine's banner on stdout.

    Raises:
        ConfigError: ``gui`` on a machine without a display (:func:`check_display`).
    """
    check_display(gui)
    with _silenced_fds():
        return bullet_client.BulletClient(connection_mode=pybullet.GUI if gui else pybullet.DIRECT)


class ClientOwner:
    """The lifecycle of an object that owns one PyBullet client in ``self._client``.

    A context manager whose exit (or :meth:`close`, or garbage collection) disconnects the client
    once; the simulators (:class:`sim.simulator.ProbeSimulator`, :class:`sim.robot.ArmSimulator`)
    share it.
    """

    _client = None

    @contextmanager
    def _connected(self, gui: bool, timestep_s: float):
        """Connect ``self._client`` for the body of a ``with`` (an ``__init__`` building the
        scene), with the simulators' world: :data:`GRAVITY`, the step, 50 solver iterations and
        cone friction. If the body raises, disconnect before the error propagates, so that a
        half-built simulator leaves no client behind."""
        self._client = connect(gui)
        try:
            self._client.setGravity(*GRAVITY)
            self._client.setTimeStep(timestep_s)
            self._client.setPhysicsEngineParameter(numSolverIterations=50, enableConeFriction=1)
            yield self._client
        except BaseException:
            self.close()
            raise

    def close(self) -> None:
        """Disconnect the PyBullet client (a no-op once closed)."""
        if self._client is not None:
            try:
                self._client.disconnect()
            except Exception:  # already disconnected
                pass
            self._client = None

    def __enter__(self: _Owner) -> _Owner:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:
        self.close()

    @property
    def client(self):
        """The PyBullet client (for rendering and tests); ``None`` once closed."""
        return self._client

    def check_open(self) -> None:
        """Raise :class:`~sim.errors.ConfigError` once closed (a reading then was an
        ``AttributeError`` on ``None``)."""
        if self._client is None:
            raise ConfigError(f"this {type(self).__name__} is closed; make a new one to measure")


__all__ = ["pybullet", "bullet_client", "connect", "ClientOwner", "GRAVITY"]
