"""The periodic world rebuild (bounding pybullet's memory) leaves every frame unchanged."""

import numpy as np

import lcd.sim.simulator as simulator
from lcd.sim.simulator import Workspace, extra_round_names


def _frames_equal(a, b) -> bool:
    return len(a.frames) == len(b.frames) and all(
        np.array_equal(x.rgb, y.rgb)
        and np.array_equal(x.instance_ids, y.instance_ids)
        and np.array_equal(x.depth, y.depth)
        and np.array_equal(x.change_mask, y.change_mask)
        for x, y in zip(a.frames, b.frames)
    )


def test_rebuilt_world_renders_the_same_rounds(monkeypatch):
    names = ["group1", *extra_round_names(3, "alternate"), "group2"]
    with Workspace("conference_room", seed=1, preset="tiny") as ws:
        once = [ws.drive(n) for n in names]  # one world for all of them
    monkeypatch.setattr(simulator, "WORLD_REBUILD_DRIVES", 2)
    with Workspace("conference_room", seed=1, preset="tiny") as ws:
        worlds, again = [], []
        for n in names:
            again.append(ws.drive(n))
            if not any(w is ws.world for w in worlds):
                worlds.append(ws.world)  # held, so a new world cannot reuse an old one's id
        assert ws._drives_in_world <= 2
    assert len(worlds) == 3  # rebuilt before the 3rd and the 5th drive
    assert all(_frames_equal(a, b) for a, b in zip(once, again))
    assert [a.objects for a in once] == [b.objects for b in again]


def test_drives_leave_no_lists_behind():
    """pybullet never releases the mesh lists it is given: the world hands it the same ones every drive."""
    import gc

    def lists() -> int:
        gc.collect()
        return sum(1 for o in gc.get_objects() if type(o) is list)

    with Workspace("living_room", seed=2, preset="tiny") as ws:
        for name in ["group1", *extra_round_names(4, "alternate")]:  # the kept lists grow to their sizes
            ws.drive(name)
        before = lists()
        rounds = [ws.drive(n) for n in extra_round_names(6, "mixed", start=10)]
        grown = lists() - before
    assert sum(len(r.objects) for r in rounds) >= 30
    # fresh lists per call left ~800 a drive here (4,800 in all); the kept ones grow only with a new mesh size
    assert grown < 800, f"{grown} more lists after 6 drives"
