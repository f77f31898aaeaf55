"""A simulated workspace: drive its route in any round and get frames with exact change masks.

Rounds are named; the name alone (with the workspace, seed and preset)
decides the round's content, so any round can be rendered in any order, in
any process, with byte-identical results:

- ``reference``: no small objects; its frames are the reference frames.
- ``group1`` / ``group2``: objects of one group (the paper's live rounds).
- ``val_group1`` / ``val_group2``: a fresh placement of that group on its own drive;
  ``val_group1_2``, ``val_group1_3`` ...: further validation drives of that group.
- ``seen_group1`` / ``seen_group2``: another fresh placement of that group, a
  test drive of the group the robot learnt from (forgetting shows there).
- ``extra_007_g1``, ``extra_008_g12`` ...: further rounds for long lifelong
  runs (``g1``: group 1, ``g2``: group 2, ``g12``: both mixed).
"""

from __future__ import annotations

import math
import re
from dataclasses import fields

import numpy as np
from tqdm.auto import tqdm

from lcd.data.types import Dataset, Frame, PlacedObject, Round
from lcd.seeding import child_rng
from lcd.sim.camera import intrinsics, view_matrices
from lcd.sim.config import WORKSPACE_CODES, SimConfig, check_workspace_kind, sim_config
from lcd.sim.lighting import Sensor, sample_lighting
from lcd.sim.objects import build_object
from lcd.sim.placement import Placer, Visibility
from lcd.sim.route import drive_poses, waypoints
from lcd.sim.workspaces import generate_layout
from lcd.sim.world import Lighting, World

PLACEMENT_SPACING = 0.15  # metres: placements are checked against this route, whatever the preset
RENDER_CHUNK_PIXELS = (
    300_000  # frames are rendered in chunks of about this many pixels, then finished together
)
WORLD_REBUILD_DRIVES = 128
"""Drives after which the pybullet world is built afresh (exactly the same scene).

pybullet keeps every visual shape and texture it was given until its client
disconnects, removed bodies' included: about 0.2 MiB per drive at the quick
preset. Rebuilding the static world (15-45 ms) bounds that memory; the frames
do not change (tests/lcd/sim/test_world_rebuild.py).
"""
_EXTRA = re.compile(r"^extra_(\d{3,})_g(1|2|12)$")
_VALIDATION = re.compile(r"^val_group(1|2)_([2-9]|[1-9]\d+)$")
_FIXED = {"reference": (), "group1": (1,), "group2": (2,), "val_group1": (1,), "val_group2": (2,),
          "seen_group1": (1,), "seen_group2": (2,)}  # fmt: skip


def _json_native(value: object) -> object:
    return list(value) if isinstance(value, tuple) else value


def round_groups(name: str) -> tuple[int, ...]:
    """The object groups of round ``name`` (see the module docstring for valid names)."""
    if name in _FIXED:
        return _FIXED[name]
    v = _VALIDATION.match(name)
    if v is not None:
        return (int(v.group(1)),)
    m = _EXTRA.match(name)
    if m is None:
        raise ValueError(
            f"invalid round name {name!r}; valid: {', '.join(_FIXED)}, val_group1|2_K (K >= 2) "
            "or extra_NNN_g1|g2|g12 (e.g. extra_000_g12)"
        )
    return tuple(int(c) for c in m.group(2))


def extra_round_names(n: int, groups: str = "mixed", start: int = 0) -> list[str]:
    """Names of ``n`` further rounds: ``groups`` is "1", "2", "mixed" (both) or "alternate"."""
    modes = {"1": ["1"], "2": ["2"], "mixed": ["12"], "alternate": ["1", "2"]}
    if groups not in modes:
        raise ValueError(f"unknown extra-round groups {groups!r}; valid: {', '.join(modes)}")
    cycle = modes[groups]
    return [f"extra_{start + i:03d}_g{cycle[i % len(cycle)]}" for i in range(n)]


class Workspace:
    """One procedurally generated workspace and the robot's route through it.

    Args:
        kind: "convenience_store", "conference_room", "living_room", "corridor"
            (or the paper's codes "CS", "CR", "LR", "COR").
        seed: decides the room, the placements, lighting and pose errors.
        preset: "tiny", "quick" or "paper" (image size, frame spacing ...).
        config: a full SimConfig instead of the preset's.
    """

    def __init__(
        self, kind: str, seed: int = 0, preset: str = "quick", config: SimConfig | None = None
    ) -> None:
        self.kind = check_workspace_kind(kind)
        self.seed = seed
        self.cfg = config if config is not None else sim_config(preset)
        self.layout = generate_layout(self.kind, seed)
        self.route = waypoints(self.layout.subgoals, self.cfg.frame_spacing, self.cfg.max_frames)
        self.intrinsics = intrinsics(self.cfg)
        self._visibility = Visibility(
            waypoints(self.layout.subgoals, PLACEMENT_SPACING), self.cfg, self.intrinsics
        )
        self._placer = Placer(self.layout, self._visibility, self.cfg)
        self._world: World | None = None
        self._drives_in_world = 0  # drives since the world was built

    @property
    def code(self) -> str:
        return WORKSPACE_CODES[self.kind]

    @property
    def world(self) -> World:
        if self._world is None:
            self._world = World(self.cfg, self.layout)
        return self._world

    def drive(self, name: str, progress: bool = False) -> Round:
        """Drive the route once in round ``name`` and return its frames."""
        groups = round_groups(name)
        # the round's random streams, made together (one after another they cost a fraction)
        streams = ("placement", "objects", "lighting", "poses", "noise")
        rngs = dict(zip(streams, (child_rng(self.seed, "round", name, s) for s in streams)))
        placements = []
        if groups:
            placements = self._placer.place(groups, rngs["placement"])
        models = [
            build_object(p.category, rngs["objects"], f"{name}/obj{i + 1}", p.position, p.yaw)
            for i, p in enumerate(placements)
        ]
        light, sensor = sample_lighting(self.cfg, rngs["lighting"])
        poses = drive_poses(self.route, self.cfg, rngs["poses"])
        if self._world is not None and self._drives_in_world >= WORLD_REBUILD_DRIVES:
            self.close()  # frees what pybullet kept of earlier drives; the next line builds anew
        world = self.world
        self._drives_in_world += 1
        for model in models:
            for tex_name, rgb in model.textures.items():
                world.add_texture(tex_name, rgb)
        world.set_objects([list(m.parts) for m in models])
        frames = self.drive_frames(name, poses, light, sensor, rngs["noise"], progress)
        objects = tuple(
            PlacedObject(i + 1, p.category, p.group, p.position, math.degrees(p.yaw), m.size, p.surface)
            for i, (p, m) in enumerate(zip(placements, models))
        )
        # JSON-native (lists, not tuples), so a round read back from a folder compares equal
        lighting = {f.name: _json_native(getattr(light, f.name)) for f in fields(light)}
        sensor_meta = {f.name: getattr(sensor, f.name) for f in fields(sensor)}
        meta = {"workspace": self.kind, "seed": self.seed, "lighting": lighting, "sensor": sensor_meta}
        return Round(name=name, frames=frames, groups=groups, objects=objects, meta=meta)

    def drive_frames(
        self,
        name: str,
        poses: list[np.ndarray],
        light: Lighting,
        sensor: Sensor,
        noise_rng: np.random.Generator,
        progress: bool = False,
    ) -> tuple[Frame, ...]:
        """The frames of round ``name`` along ``poses`` in the current scene (the per-frame part of ``drive``).

        Rendering, rgb, depth, instance ids from the segmentation buffer, change
        masks and sensor noise, finished in chunks of frames.
        """
        world = self.world
        views = view_matrices(poses)
        bar = tqdm(total=len(poses), desc=f"{self.code} {name}", leave=False) if progress else None
        frames = []
        chunk = max(1, RENDER_CHUNK_PIXELS // (self.cfg.width * self.cfg.height))
        for start in range(0, len(poses), chunk):
            part = slice(start, start + chunk)
            rgb, depth, instances = world.render_frames(
                poses[part], light, views[part], None if bar is None else bar.update
            )
            rgb, masks = sensor.apply(rgb, noise_rng), instances > 0
            for j, pose in enumerate(poses[part]):
                frames.append(
                    Frame(
                        index=start + j,
                        rgb=rgb[j],
                        pose=pose,
                        intrinsics=self.intrinsics,
                        reference_index=None if name == "reference" else start + j,
                        change_mask=masks[j],
                        instance_ids=instances[j],
                        depth=depth[j],
                    )
                )
        if bar is not None:
            bar.close()
        return tuple(frames)

    def dataset(
        self,
        test_group: int,
        extra_rounds: int = 0,
        extra_groups: str = "retrain",
        progress: bool = False,
        seen_test: bool = False,
        validation_drives: int = 1,
    ) -> Dataset:
        """The paper's dataset ``<code>-<test_group>``: reference, retrain (other group), validation, test.

        ``extra_rounds`` further drives follow the retraining round; ``extra_groups``
        is "retrain" (the retraining group, so the test group stays unseen: the
        default), or "1", "2", "mixed", "alternate" as in ``extra_round_names``.
        ``seen_test`` adds ``seen_group<other>``, a held-out placement of the
        retraining group (``Dataset.test_seen``). ``validation_drives`` > 1 adds
        ``val_group<other>_2`` ... (``Dataset.validation_extra``), fresh placements
        of the retraining group that validation pools with ``val_group<other>``.
        """
        if (
            not isinstance(validation_drives, int)
            or isinstance(validation_drives, bool)
            or validation_drives < 1
        ):
            raise ValueError(f"validation_drives must be an int >= 1, got {validation_drives!r}")
        if test_group not in (1, 2):
            raise ValueError(f"test_group must be 1 or 2, got {test_group!r}")
        other = 3 - test_group
        if extra_groups == "retrain":
            extra_groups = str(other)
        rounds = {
            n: self.drive(n, progress)
            for n in ("reference", f"group{other}", f"val_group{other}", f"group{test_group}")
        }
        extra = tuple(self.drive(n, progress) for n in extra_round_names(extra_rounds, extra_groups))
        seen = self.drive(f"seen_group{other}", progress) if seen_test else None
        more_val = tuple(
            self.drive(f"val_group{other}_{k}", progress) for k in range(2, validation_drives + 1)
        )
        return Dataset(
            name=f"{self.code}-{test_group}",
            workspace=self.kind,
            reference=rounds["reference"],
            retrain=rounds[f"group{other}"],
            validation=rounds[f"val_group{other}"],
            test=rounds[f"group{test_group}"],
            extra=extra,
            test_seen=seen,
            validation_extra=more_val,
        )

    def close(self) -> None:
        if self._world is not None:
            self._world.close()
            self._world = None
        self._drives_in_world = 0

    def __enter__(self) -> Workspace:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
