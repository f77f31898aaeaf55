"""The four workspace kinds of the paper, generated procedurally from a seed.

- convenience store (CS): shelf aisles, a counter, a fridge row; a serpentine route.
- conference room (CR): a long table with chairs, a credenza; a loop around the table.
- living room (LR): sofa, rug, low table, TV stand, bookshelf; a loop around the low table.
- corridor (COR): long and narrow, doors on both walls, benches; there and back.
"""

from __future__ import annotations

import math

import numpy as np

from lcd.seeding import child_rng
from lcd.sim.config import check_workspace_kind
from lcd.sim.furniture import SceneBuilder, cabinet, chair, plant, shelf_unit, shell, sofa, table
from lcd.sim.layout import Layout

WALL_HEIGHT = 2.6  # metres


def convenience_store(b: SceneBuilder) -> Layout:
    rng = b.rng
    n_units = int(rng.integers(2, 4))
    aisle, unit_depth, wall_depth = rng.uniform(1.2, 1.5), rng.uniform(0.6, 0.8), 0.45
    width = 2 * wall_depth + n_units * unit_depth + (n_units + 1) * aisle
    unit_len = rng.uniform(3.0, 4.5)
    length = unit_len + 2 * rng.uniform(1.6, 2.2)
    shell(b, length, width, WALL_HEIGHT, "tiles", rng.uniform(0.6, 1.2))
    y = -width / 2
    aisle_ys = []
    shelf_unit(b, 0.0, y + wall_depth / 2, unit_len + 1.0, wall_depth, rng.uniform(1.4, 1.9), 4, False)
    y += wall_depth
    for _ in range(n_units):
        aisle_ys.append(y + aisle / 2)
        y += aisle
        shelf_unit(b, 0.0, y + unit_depth / 2, unit_len, unit_depth, rng.uniform(1.2, 1.6), 3, True)
        y += unit_depth
    aisle_ys.append(y + aisle / 2)
    shelf_unit(
        b, 0.0, width / 2 - wall_depth / 2, unit_len + 1.0, wall_depth, rng.uniform(1.4, 1.9), 4, False
    )
    # counter and fridge at the two ends
    cabinet(b, "counter", -length / 2 + 0.35, 0.0, 0.3, min(0.9, width / 4), 0.9, "wood")
    cabinet(b, "fridge", length / 2 - 0.3, 0.0, 0.3, min(1.2, width / 4), 1.9, "metal")
    x_end = unit_len / 2 + 0.65
    subgoals = []
    for i, ay in enumerate(aisle_ys):
        xs = (-x_end, x_end) if i % 2 == 0 else (x_end, -x_end)
        subgoals += [(xs[0], ay), (xs[1], ay)]
    return b.layout((length, width), WALL_HEIGHT, subgoals)


def conference_room(b: SceneBuilder) -> Layout:
    rng = b.rng
    t_len, t_wid = rng.uniform(2.2, 3.4), rng.uniform(1.0, 1.4)
    clearance = 1.25  # metres from table edge to the route (chairs in between)
    length = t_len + 2 * (clearance + rng.uniform(0.9, 1.3))
    width = t_wid + 2 * (clearance + rng.uniform(0.8, 1.1))
    shell(b, length, width, WALL_HEIGHT, "carpet", rng.uniform(0.5, 1.0))
    table(b, "table", 0.0, 0.0, t_len, t_wid, 0.72)
    chair_rgba = b.colour(0.05, 0.6)
    n_side = max(2, int(t_len / 0.75))
    for i in range(n_side):
        x = -t_len / 2 + (i + 0.5) * t_len / n_side
        for sy in (-1, 1):
            if rng.random() < 0.85:
                chair(
                    b,
                    x + rng.normal(0, 0.05),
                    sy * (t_wid / 2 + 0.3),
                    -sy * math.pi / 2 + rng.normal(0, 0.15),
                    chair_rgba,
                )
    for sx in (-1, 1):
        if rng.random() < 0.6:
            chair(b, sx * (t_len / 2 + 0.3), 0.0, math.pi if sx > 0 else 0.0, chair_rgba)
    # along the walls: credenza (usable top), whiteboard, plants in corners
    cabinet(b, "credenza", rng.uniform(-0.5, 0.5) * length / 3, width / 2 - 0.25, 0.8, 0.22, 0.75, "wood")
    b.box(
        "whiteboard",
        (0.0, -width / 2 + 0.01, 1.35),
        (min(1.2, length / 4), 0.008, 0.5),
        rgba=(0.97, 0.97, 0.97, 1),
    )
    for sx, sy in ((-1, -1), (1, 1)):
        plant(b, sx * (length / 2 - 0.35), sy * (width / 2 - 0.35))
    xr, yr = t_len / 2 + clearance, t_wid / 2 + clearance
    subgoals = [(-xr, -yr), (xr, -yr), (xr, yr), (-xr, yr), (-xr, -yr + 0.6)]
    return b.layout((length, width), WALL_HEIGHT, subgoals)


def living_room(b: SceneBuilder) -> Layout:
    rng = b.rng
    length, width = rng.uniform(5.6, 7.0), rng.uniform(4.6, 5.8)
    shell(b, length, width, WALL_HEIGHT, "wood", rng.uniform(0.6, 1.0))
    sofa_depth, stand_depth = 0.9, 0.45
    y_high = width / 2 - sofa_depth - 0.5  # route's far side, in front of the sofa
    y_low = -width / 2 + stand_depth + 0.55  # route's near side, in front of the TV stand
    xr = length / 2 - 1.0
    sofa_len = min(rng.uniform(1.8, 2.4), length - 2.4)
    sofa_x = rng.uniform(-0.3, 0.3)
    sofa(b, sofa_x, width / 2 - sofa_depth / 2, sofa_len, sofa_depth, 1)
    ct_len, ct_wid = rng.uniform(0.8, 1.2), rng.uniform(0.45, 0.6)
    ct_y = (y_low + y_high) / 2
    rug_tex = b.texture(str(rng.choice(["carpet", "poster"])))
    b.box(
        "rug", (sofa_x, ct_y, 0.003), (ct_len / 2 + 0.5, ct_wid / 2 + 0.35, 0.003), texture=rug_tex, tile=None
    )
    b.surface("rug", sofa_x, ct_y, ct_len / 2 + 0.5, ct_wid / 2 + 0.35, 0.006)
    table(b, "low_table", sofa_x, ct_y, ct_len, ct_wid, 0.42)
    stand_len = rng.uniform(1.2, 1.8)
    cabinet(b, "tv_stand", sofa_x, -width / 2 + stand_depth / 2, stand_len / 2, stand_depth / 2, 0.5, "wood")
    tv_w = stand_len * 0.45
    b.box(
        "tv",
        (sofa_x, -width / 2 + 0.12, 0.5 + 0.05 + tv_w * 0.3),
        (tv_w, 0.03, tv_w * 0.3),
        rgba=(0.03, 0.03, 0.04, 1),
    )
    b.box(
        "bookshelf",
        (-length / 2 + 0.18, rng.uniform(-0.6, 0.6), 0.9),
        (0.17, 0.6, 0.9),
        texture=b.texture("books"),
        tile=0.6,
    )
    b.obstacle(-length / 2 + 0.18, 0.0, 0.17, 1.2)
    plant(b, length / 2 - 0.35, -width / 2 + 0.35)
    arm_x = length / 2 - 0.45
    cabinet(b, "armchair", arm_x, width / 2 - 0.45, 0.4, 0.4, 0.45, "fabric")
    b.urdf(
        "teddy",
        "teddy_vhacd.urdf",
        (sofa_x + sofa_len / 4, width / 2 - sofa_depth / 2, 0.47),
        1.5,
        yaw=-math.pi / 2,
    )
    b.urdf("mug", "objects/mug.urdf", (sofa_x + 0.2, ct_y + 0.05, 0.42), 1.0, yaw=float(rng.uniform(0, 6.28)))
    subgoals = [(-xr, y_low), (xr, y_low), (xr, y_high), (-xr, y_high), (-xr, y_low + 0.5)]
    return b.layout((length, width), WALL_HEIGHT, subgoals)


def corridor(b: SceneBuilder) -> Layout:
    rng = b.rng
    length, width = rng.uniform(12.0, 18.0), rng.uniform(2.0, 2.6)
    shell(b, length, width, WALL_HEIGHT, str(rng.choice(["tiles", "carpet"])), rng.uniform(0.5, 1.0))
    door_tex = b.texture("door")
    for sy in (-1, 1):
        x = -length / 2 + rng.uniform(0.8, 2.0)
        while x < length / 2 - 1.0:
            b.box(
                "door", (x, sy * (width / 2 - 0.015), 1.03), (0.45, 0.015, 1.03), texture=door_tex, tile=None
            )
            b.box(
                "door_frame", (x, sy * (width / 2 - 0.01), 2.1), (0.52, 0.01, 0.04), rgba=(0.3, 0.3, 0.3, 1)
            )
            x += rng.uniform(2.5, 4.5)
    bench_depth = 0.32
    for _ in range(int(rng.integers(1, 3))):
        side = float(rng.choice([-1, 1]))
        bx = rng.uniform(-length / 2 + 2.0, length / 2 - 2.0)
        cabinet(b, "bench", bx, side * (width / 2 - bench_depth / 2), 0.7, bench_depth / 2, 0.45, "wood")
    cabinet(b, "cabinet", length / 2 - 0.3, 0.0, 0.25, min(0.5, width / 4), 1.0, "metal")
    ex = rng.uniform(-2.0, 2.0)
    b.cylinder("extinguisher", (ex, -width / 2 + 0.1, 0.3), 0.08, 0.55, (0.8, 0.05, 0.05, 1))
    b.obstacle(ex, -width / 2 + 0.1, 0.1, 0.1)
    off = 0.3
    x0, x1 = -length / 2 + 0.7, length / 2 - 1.1
    subgoals = [(x0, -off), (x1, -off), (x1, off), (x0, off)]
    return b.layout((length, width), WALL_HEIGHT, subgoals)


_GENERATORS = {
    "convenience_store": convenience_store,
    "conference_room": conference_room,
    "living_room": living_room,
    "corridor": corridor,
}


def generate_layout(kind: str, seed: int) -> Layout:
    """The layout of workspace ``kind`` for ``seed``: a pure function, the same in every process."""
    kind = check_workspace_kind(kind)
    rng: np.random.Generator = child_rng(seed, "layout", kind)
    return _GENERATORS[kind](SceneBuilder(kind, seed, rng))
