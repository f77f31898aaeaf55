import pytest

from lcd.sim.simulator import Workspace


@pytest.fixture(scope="module")
def tiny_lr():
    """A tiny-preset living room with its reference and group-1 rounds."""
    with Workspace("living_room", seed=3, preset="tiny") as ws:
        yield ws, ws.drive("reference"), ws.drive("group1")
