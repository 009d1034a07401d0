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
