"""The PyBullet client's lifecycle shared by the simulators (sim.engine.ClientOwner)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from sim.engine import ClientOwner, connect, pybullet


class _Owner(ClientOwner):
    def __init__(self) -> None:
        self._client = connect()


def test_leaving_the_context_disconnects_the_client_once() -> None:
    with _Owner() as owner:
        client_id = owner.client._client
        assert pybullet.isConnected(physicsClientId=client_id)
    assert owner.client is None
    assert not pybullet.isConnected(physicsClientId=client_id)
    owner.close()  # a second close is a no-op
    assert owner.client is None


def test_an_unconnected_owner_closes_quietly() -> None:
    owner = ClientOwner()
    owner.close()
    assert owner.client is None


def test_a_simulator_whose_scene_fails_to_build_leaves_no_client(monkeypatch) -> None:
    import sim.engine as engine
    from sim.errors import SceneError
    from sim.probes import get_probe
    from sim.scenes import PlanarPhantom
    from sim.simulator import ProbeSimulator

    made = []

    def recording_connect(gui: bool = False):
        made.append(connect(gui))
        return made[-1]

    class Unbuildable(PlanarPhantom):
        def _collision_shapes(self, client):
            raise SceneError("no collision geometry here")

    monkeypatch.setattr(engine, "connect", recording_connect)
    try:
        ProbeSimulator(Unbuildable(), get_probe("linear"))
    except SceneError as exc:
        # Held, the error's traceback keeps the half-built simulator alive (as a caller that
        # logs or re-raises it would): its client must be closed already, not at collection.
        error = exc
    assert "no collision geometry" in str(error)
    assert len(made) == 1 and not pybullet.isConnected(physicsClientId=made[0]._client)


def test_a_connection_prints_nothing_on_a_piped_stdout() -> None:
    # On a pipe C's stdout is block-buffered unless PYTHONUNBUFFERED is set (as it is in many CI
    # shells): PyBullet's "argv[0]=" then reached the output after the redirect, breaking --json.
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}
    env["PYTHONPATH"] = str(Path(__file__).resolve().parents[2])
    code = "import sim.engine as e; c = e.connect(); c.disconnect(); e.connect(); print('{}')"
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == "{}\n" and proc.stderr == ""


def test_silenced_output_stays_out_of_a_callers_swapped_streams() -> None:
    # An in-process CLI run captures sys.stdout in a buffer; a library's Python print inside the
    # silenced block (Warp's banner, on anny's first body) must not reach it.
    import contextlib
    import io

    from sim.engine import _silenced_fds

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        with _silenced_fds():
            print("banner")
            print("warning", file=sys.stderr)
        print("record")
    assert out.getvalue() == "record\n" and err.getvalue() == ""
