import math

import numpy as np
import pybullet as pb

from lcd.sim.camera import (
    camera_pose,
    horizontal_fov_deg,
    intrinsics,
    linear_depth,
    project,
    projection_matrix,
    view_matrix,
)
from lcd.sim.config import sim_config


def test_intrinsics_follow_the_d455_vertical_fov():
    cfg = sim_config("paper")
    k = intrinsics(cfg)
    assert k.fx == k.fy
    assert (
        2 * math.degrees(math.atan(cfg.height / 2 / k.fy)) == np.float64(65.0).item()
        or abs(2 * math.degrees(math.atan(cfg.height / 2 / k.fy)) - 65.0) < 1e-9
    )
    assert 80.0 < horizontal_fov_deg(cfg) < 82.0


def test_camera_sits_on_the_robot_and_looks_down():
    cfg = sim_config("quick")
    pose = camera_pose(1.0, 2.0, 0.0, cfg)
    assert np.allclose(pose[:3, 3], (1.0 + cfg.camera_forward, 2.0, cfg.camera_height))
    forward = pose[:3, 2]
    assert forward[0] > 0.9 and forward[2] < 0  # ahead, pitched down
    assert (
        math.degrees(math.asin(-forward[2])) == np.float64(cfg.camera_pitch_deg).item()
        or abs(math.degrees(math.asin(-forward[2])) - cfg.camera_pitch_deg) < 1e-9
    )


def test_projection_and_depth_agree_with_the_renderer():
    cfg = sim_config("quick")
    c = pb.connect(pb.DIRECT)
    try:
        vis = pb.createVisualShape(pb.GEOM_SPHERE, radius=0.05, physicsClientId=c)
        centre = (2.0, 0.5, 0.2)
        body = pb.createMultiBody(0, -1, vis, basePosition=centre, physicsClientId=c)
        pose = camera_pose(0.0, 0.0, 0.1, cfg)
        _, _, _, zbuf, seg = pb.getCameraImage(
            cfg.width,
            cfg.height,
            view_matrix(pose),
            projection_matrix(cfg),
            renderer=pb.ER_TINY_RENDERER,
            physicsClientId=c,
        )
    finally:
        pb.disconnect(c)
    seg = np.asarray(seg).reshape(cfg.height, cfg.width)
    ys, xs = np.nonzero(seg == body)
    uv, z = project(np.array([centre]), pose, intrinsics(cfg))
    assert abs(xs.mean() - uv[0, 0]) < 1.0 and abs(ys.mean() - uv[0, 1]) < 1.0
    depth = linear_depth(np.asarray(zbuf, np.float32).reshape(cfg.height, cfg.width), cfg)
    assert abs(depth[seg == body].min() - (z[0] - 0.05)) < 0.03
