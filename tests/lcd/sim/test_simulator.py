import hashlib
import json
import subprocess
import sys

import numpy as np
import pytest

from lcd.sim.config import WORKSPACE_KINDS, sim_config
from lcd.sim.objects import GROUPS
from lcd.sim.simulator import Workspace, extra_round_names, round_groups
from lcd.sim.world import World

_DIGEST = """
import hashlib, json, sys
from lcd.sim.simulator import Workspace
kind, seed, names = sys.argv[1], int(sys.argv[2]), sys.argv[3].split(",")
with Workspace(kind, seed=seed, preset="tiny") as ws:
    out = {}
    for name in names:
        h = hashlib.sha256()
        for f in ws.drive(name).frames:
            for a in (f.rgb, f.change_mask, f.instance_ids, f.depth, f.pose):
                h.update(a.tobytes())
        out[name] = h.hexdigest()
print(json.dumps(out))
"""


def _digests(kind: str, seed: int, names: list[str]) -> dict[str, str]:
    res = subprocess.run(
        [sys.executable, "-c", _DIGEST, kind, str(seed), ",".join(names)],
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(res.stdout.strip().splitlines()[-1])


def test_frames_are_byte_identical_across_processes_and_orders():
    # One process renders group1 first; another renders it after two other rounds.
    a = _digests("corridor", 5, ["group1"])
    b = _digests("corridor", 5, ["reference", "group2", "group1"])
    assert a["group1"] == b["group1"]
    # and the same in this process
    with Workspace("corridor", seed=5, preset="tiny") as ws:
        h = hashlib.sha256()
        for f in ws.drive("group1").frames:
            for arr in (f.rgb, f.change_mask, f.instance_ids, f.depth, f.pose):
                h.update(arr.tobytes())
    assert h.hexdigest() == a["group1"]


def test_reference_round_has_no_change(tiny_lr):
    _, ref, _ = tiny_lr
    assert ref.groups == () and ref.objects == ()
    assert all(not f.change_mask.any() and not f.instance_ids.any() for f in ref.frames)
    assert all(f.reference_index is None for f in ref.frames)


def test_live_masks_are_the_visible_objects_of_the_round(tiny_lr):
    _, ref, live = tiny_lr
    ids = {o.instance_id for o in live.objects}
    seen = set()
    for f in live.frames:
        assert np.array_equal(f.change_mask, f.instance_ids > 0)
        seen |= set(np.unique(f.instance_ids[f.instance_ids > 0]).tolist())
        assert f.reference_index == f.index
    assert seen and seen <= ids
    assert sum(f.change_mask.any() for f in live.frames) >= len(live) // 3


def test_masks_are_exact_objects_change_only_masked_pixels():
    # Same pose and light with and without the round's objects, no sensor noise:
    # every pixel outside the mask is unchanged, and the masked pixels show the objects.
    with Workspace("conference_room", seed=1, preset="tiny", config=sim_config("quick")) as ws:
        live = ws.drive("group2")
        light_meta = live.meta["lighting"]
        from lcd.sim.world import Lighting

        light = Lighting(**{k: tuple(v) if isinstance(v, list) else v for k, v in light_meta.items()})
        frame = max(live.frames, key=lambda f: int(f.change_mask.sum()))
        with_objects, _, inst = ws.world.render(frame.pose, light)
        ws.world.set_objects([])
        empty, _, inst_empty = ws.world.render(frame.pose, light)
    mask = inst > 0
    assert mask.sum() > 20 and not inst_empty.any()
    assert np.array_equal(with_objects[~mask], empty[~mask])
    changed = np.any(with_objects != empty, axis=-1)
    assert changed[mask].mean() > 0.5


def test_occluded_object_is_not_change():
    cfg = sim_config("quick")
    from lcd.shapes.parts import Part
    from lcd.sim.camera import camera_pose
    from lcd.sim.layout import Layout
    from lcd.sim.world import Lighting

    wall = Part("box", (0.05, 1.0, 0.5), (1.5, 0.0, 0.5))
    layout = Layout("living_room", 0, (6.0, 6.0), 2.6, (Part("box", (3, 3, 0.01), (0, 0, -0.01)), wall))
    light = Lighting((0.3, 0.3, 0.9), (1, 1, 1), 0.6, 0.4, 0.0)
    pose = camera_pose(0.0, 0.0, 0.0, cfg)
    with World(cfg, layout) as world:
        world.set_objects([[Part("box", (0.05, 0.05, 0.05), (2.5, 0.0, 0.05))]])  # behind the wall
        _, _, hidden = world.render(pose, light)
        world.set_objects([[Part("box", (0.05, 0.05, 0.05), (1.0, 0.0, 0.05))]])  # in front of it
        _, _, visible = world.render(pose, light)
    assert not hidden.any()
    assert visible.any()


@pytest.mark.parametrize("group", [1, 2])
def test_groups_hold_their_object_types(group):
    with Workspace("corridor", seed=2, preset="tiny") as ws:
        rnd = ws.drive(f"group{group}")
    cats = {o.category for o in rnd.objects}
    assert cats == set(GROUPS[group])
    assert all(o.group == group for o in rnd.objects)


def test_mixed_extra_round_holds_both_groups():
    with Workspace("living_room", seed=0, preset="tiny") as ws:
        rnd = ws.drive(extra_round_names(1, "mixed")[0])
    assert {o.group for o in rnd.objects} == {1, 2}


def test_ic_card_has_real_size():
    with Workspace("corridor", seed=2, preset="tiny") as ws:
        rnd = ws.drive("group2")
    card = next(o for o in rnd.objects if o.category == "ic_card")
    assert card.size[:2] == pytest.approx((0.0856, 0.05398))


def test_pose_error_misaligns_drives(tiny_lr):
    ws, ref, live = tiny_lr
    d_pos = [np.linalg.norm(r.pose[:2, 3] - f.pose[:2, 3]) for r, f in zip(ref.frames, live.frames)]
    assert 0.005 < float(np.mean(d_pos)) < 0.15  # a few centimetres
    # static regions differ because of the pose error, not only the lighting
    diffs = [np.abs(r.depth - f.depth)[~f.change_mask].mean() for r, f in zip(ref.frames, live.frames)]
    assert float(np.mean(diffs)) > 0.005  # metres of depth disagreement


def test_without_pose_noise_drives_line_up():
    cfg = sim_config("tiny", pos_noise=0.0, yaw_noise_deg=0.0, tilt_noise_deg=0.0)
    with Workspace("living_room", seed=3, config=cfg) as ws:
        a, b = ws.drive("reference"), ws.drive("val_group1")
    for fa, fb in zip(a.frames, b.frames):
        assert np.array_equal(fa.pose, fb.pose)
        assert np.array_equal(fa.depth[~fb.change_mask], fb.depth[~fb.change_mask])


def test_lighting_differs_between_rounds(tiny_lr):
    _, ref, live = tiny_lr
    assert ref.meta["lighting"] != live.meta["lighting"]
    assert ref.meta["sensor"] != live.meta["sensor"]


@pytest.mark.parametrize("kind", WORKSPACE_KINDS)
def test_every_kind_renders(kind):
    with Workspace(kind, seed=0, preset="tiny") as ws:
        rnd = ws.drive("group1")
    assert len(rnd) == sim_config("tiny").max_frames
    f = rnd.frames[0]
    assert f.rgb.shape == (48, 64, 3) and f.rgb.dtype == np.uint8
    assert f.depth.dtype == np.float32 and (f.depth > 0).all()
    assert f.rgb.std() > 5  # not a blank image


def test_dataset_protocol():
    with Workspace("LR", seed=0, preset="tiny") as ws:
        ds = ws.dataset(test_group=1, extra_rounds=1)
    assert ds.name == "LR-1"
    assert ds.retrain.groups == (2,) and ds.validation.groups == (2,) and ds.test.groups == (1,)
    assert ds.validation.objects != ds.retrain.objects  # its own placement
    assert len(ds.extra) == 1


def test_round_names_are_checked():
    assert round_groups("extra_012_g12") == (1, 2)
    with pytest.raises(ValueError, match="invalid round name"):
        round_groups("group3")
    with pytest.raises(ValueError, match="valid kinds"):
        Workspace("kitchen", preset="tiny")
    with pytest.raises(ValueError, match="valid presets"):
        Workspace("LR", preset="huge")
