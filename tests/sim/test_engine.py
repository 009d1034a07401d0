"""The PyBullet client's lifecycle shared by the simulators (sim.engine.ClientOwner)."""

from __future__ import annotations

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
