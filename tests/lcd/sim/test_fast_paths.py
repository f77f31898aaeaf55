"""The simulator's fast paths give the same numbers, bit for bit, as the plain computations.

Rounds feed generation-1 caches keyed by a hash of their frames: a faster
path that changed one bit would silently invalidate them. Each test here
pins a fast path to the straightforward formulation it replaced.
"""

import math

import numpy as np
import pytest

from lcd.seeding import child_rng
from lcd.shapes.parts import Part
from lcd.sim.camera import _CV_TO_GL, camera_pose, camera_poses, linear_depth, view_matrices, view_matrix
from lcd.sim.config import sim_config
from lcd.sim.layout import Layout
from lcd.sim.lighting import _QUANTILES, Sensor, random_bytes
from lcd.sim.placement import Visibility, _Draws, _Path
from lcd.sim.route import waypoints
from lcd.sim.simulator import Workspace
from lcd.sim.world import Lighting, World, _linear_depth_in_place


def _same(a, b) -> bool:
    """Equal as float64 bits (so -0.0 differs from 0.0), shapes included."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    return a.shape == b.shape and a.tobytes() == b.tobytes()


def _same_future(g1: np.random.Generator, g2: np.random.Generator) -> bool:
    """The two generators draw the same from here on (half words, then doubles)."""
    words = [g.integers(0, 2**32, 5, dtype=np.uint32) for g in (g1, g2)]
    return np.array_equal(*words) and np.array_equal(g1.random(10), g2.random(10))


def test_camera_poses_are_camera_pose_one_by_one():
    cfg = sim_config("quick")
    rng = np.random.default_rng(0)
    n = 50
    x, y, yaw = rng.uniform(-8, 8, n), rng.uniform(-8, 8, n), rng.uniform(-7, 7, n)
    pitch, roll = rng.normal(0, 0.01, n), rng.normal(0, 0.01, n)
    batch = camera_poses(x, y, yaw, cfg, pitch, roll)
    assert _same(batch, [camera_pose(x[i], y[i], yaw[i], cfg, pitch[i], roll[i]) for i in range(n)])
    assert _same(camera_poses(x, y, yaw, cfg), [camera_pose(x[i], y[i], yaw[i], cfg) for i in range(n)])


def _view_matrix_reference(pose: np.ndarray) -> list[float]:
    rot_t = pose[:3, :3].T
    view = np.empty((4, 4))
    view[:3, :3] = rot_t * _CV_TO_GL[:, None]
    view[:3, 3] = -(rot_t @ pose[:3, 3]) * _CV_TO_GL
    view[3] = (0.0, 0.0, 0.0, 1.0)
    return view.T.reshape(-1).tolist()


def test_view_matrices_are_the_plain_view_matrix():
    cfg = sim_config("tiny")
    rng = np.random.default_rng(1)
    poses = [
        camera_pose(*rng.uniform(-8, 8, 2), rng.uniform(-7, 7), cfg, *rng.normal(0, 0.01, 2))
        for _ in range(40)
    ]
    assert _same(view_matrices(poses), [_view_matrix_reference(p) for p in poses])
    assert _same(view_matrix(poses[0]), _view_matrix_reference(poses[0]))


@pytest.mark.parametrize("n", [8, 12, 7, 9216])
@pytest.mark.parametrize("pending_half_word", [False, True])
def test_random_bytes_are_generator_bytes(n, pending_half_word):
    a, b = child_rng(4, "bytes"), child_rng(4, "bytes")
    if pending_half_word:
        a.integers(0, 9, dtype=np.uint32)
        b.integers(0, 9, dtype=np.uint32)
    for _ in range(3):
        assert random_bytes(a, n).tobytes() == b.bytes(n)
    assert _same_future(a, b)


def test_draws_are_the_generator_scalar_calls():
    cdf = np.cumsum([0.1, 0.4, 0.2, 0.3])
    cdf /= cdf[-1]
    for gen in (child_rng(5, "draws"), np.random.Generator(np.random.MT19937(5))):
        ref = np.random.Generator(type(gen.bit_generator)())
        ref.bit_generator.state = gen.bit_generator.state
        gen.integers(0, 9, dtype=np.uint32)  # a pending half word
        ref.integers(0, 9, dtype=np.uint32)
        draws = _Draws(gen)
        for i in range(300):  # more than one block
            if i % 3 == 0:
                assert draws.uniform(-2.5, 1.0 + i) == ref.uniform(-2.5, 1.0 + i)
            elif i % 3 == 1:
                assert draws.random() == ref.random()
            else:
                assert draws.choice(cdf) == int(ref.choice(4, p=[0.1, 0.4, 0.2, 0.3]))
        draws.close()
        assert _same_future(gen, ref)


def _distance_reference(x: float, y: float, subgoals: np.ndarray) -> float:
    a, b = subgoals[:-1], subgoals[1:]
    ab = b - a
    t = np.clip(((np.array([x, y]) - a) * ab).sum(1) / np.maximum((ab * ab).sum(1), 1e-12), 0.0, 1.0)
    closest = a + t[:, None] * ab
    return float(np.min(np.hypot(closest[:, 0] - x, closest[:, 1] - y)))


def test_path_distance_and_visibility_are_the_plain_formulas():
    ws = Workspace("conference_room", seed=1, preset="tiny")
    subgoals = np.asarray(ws.layout.subgoals, dtype=np.float64)
    path = _Path(subgoals)
    route = waypoints(ws.layout.subgoals, 0.15)
    visible = Visibility(route, ws.cfg, ws.intrinsics)
    world_to_cam = np.linalg.inv(np.stack([camera_pose(x, y, a, ws.cfg) for x, y, a in route]))
    rng = np.random.default_rng(6)
    seen = 0
    for _ in range(2000):
        x, y = float(rng.uniform(-6, 6)), float(rng.uniform(-6, 6))
        assert path.distance(x, y) == _distance_reference(x, y, subgoals)
        cam = world_to_cam[:, :3, :3] @ np.array([x, y, 0.01]) + world_to_cam[:, :3, 3]
        z = cam[:, 2]
        ok = (z >= ws.cfg.object_min_distance) & (z <= ws.cfg.object_max_distance)
        k = ws.intrinsics
        u = k.fx * cam[ok, 0] / z[ok] + k.cx
        v = k.fy * cam[ok, 1] / z[ok] + k.cy
        mu, mv = 0.05 * k.width, 0.05 * k.height
        plain = bool(np.any((u >= mu) & (u <= k.width - mu) & (v >= mv) & (v <= k.height - mv)))
        assert visible((x, y, 0.01)) == plain
        seen += plain
    assert 0 < seen < 2000


def test_depth_in_place_is_linear_depth():
    cfg = sim_config("quick")
    z = np.random.default_rng(8).random((3, 96, 128), dtype=np.float32)
    plain = linear_depth(z, cfg)
    assert np.array_equal(_linear_depth_in_place(z.copy(), cfg), plain)


def test_sensor_is_the_plain_formula():
    sensor = Sensor(gain=1.07, noise_std=3.9)
    rgb = np.random.default_rng(9).integers(0, 256, (48, 64, 3), dtype=np.uint8)  # saturates at both ends
    a, b = child_rng(9, "noise"), child_rng(9, "noise")
    levels = np.rint(_QUANTILES * sensor.noise_std).astype(np.int64)
    gained = np.clip(np.rint(rgb * sensor.gain), 0, 255)
    draws = np.frombuffer(b.bytes(rgb.size), np.uint8).reshape(rgb.shape)
    plain = np.clip(gained + levels[draws], 0, 255).astype(np.uint8)
    assert np.array_equal(sensor.apply(rgb, a), plain)


def test_sensor_on_a_stack_is_frame_by_frame():
    sensor = Sensor(gain=1.04, noise_std=2.5)
    frames = np.random.default_rng(7).integers(0, 256, (5, 48, 64, 3), dtype=np.uint8)
    a, b = child_rng(7, "noise"), child_rng(7, "noise")
    stacked = sensor.apply(frames, a)
    assert np.array_equal(stacked, np.stack([sensor.apply(f, b) for f in frames]))
    assert np.array_equal(
        Sensor(gain=0.95, noise_std=0.0).apply(frames, a)[2], Sensor(0.95, 0.0).apply(frames[2], b)
    )


def test_render_frames_is_render_one_by_one():
    with Workspace("living_room", seed=2, preset="tiny") as ws:
        rnd = ws.drive("group1")
        light = Lighting(
            **{k: tuple(v) if isinstance(v, list) else v for k, v in rnd.meta["lighting"].items()}
        )
        poses = [f.pose for f in rnd.frames[:5]]
        rgb, depth, inst = ws.world.render_frames(poses, light)
        for i, pose in enumerate(poses):
            one = ws.world.render(pose, light)
            assert all(np.array_equal(x[i], y) for x, y in zip((rgb, depth, inst), one))
        assert inst.any()


def test_instance_ids_ignore_the_links_of_static_bodies():
    # a static urdf with links shares the segmentation's link bits with the round's objects
    cfg = sim_config("quick")
    floor = Part("box", (3, 3, 0.01), (0, 0, -0.01))
    robot = Part("urdf", (1.0,), (1.6, -0.35, 0.0), urdf="r2d2.urdf")
    layout = Layout("living_room", 0, (6.0, 6.0), 2.6, (floor, robot))
    light = Lighting((0.3, 0.3, 0.9), (1, 1, 1), 0.6, 0.4, 0.0)
    pose = camera_pose(0.0, 0.0, 0.0, cfg)
    with World(cfg, layout) as world:
        boxes = [[Part("box", (0.05, 0.05, 0.05), (1.2, y, 0.05))] for y in (0.3, 0.5)]
        world.set_objects(boxes)
        _, _, inst = world.render(pose, light)
        seg = np.asarray(world.camera_image(pose, light)[4]).reshape(cfg.height, cfg.width)
        assert world._static_links
    robot_links = (seg >= 0) & (seg >> 24 > 0) & ((seg & 0xFFFFFF) != world._objects_body)
    assert robot_links.any()  # the case the body check exists for
    assert set(np.unique(inst)) == {0, 1, 2}
    assert not inst[robot_links].any()
    assert math.isclose(float((inst > 0).mean()), float(((seg & 0xFFFFFF) == world._objects_body).mean()))
