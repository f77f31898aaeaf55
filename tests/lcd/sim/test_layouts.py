import math

import numpy as np
import pytest

from lcd.sim.config import WORKSPACE_KINDS, sim_config
from lcd.sim.route import waypoints
from lcd.sim.workspaces import generate_layout

ROBOT_HALF_WIDTH = 0.1725  # metres: half of the 345 mm base


@pytest.mark.parametrize("kind", WORKSPACE_KINDS)
def test_layout_is_a_pure_function_of_the_seed(kind):
    assert generate_layout(kind, 4) == generate_layout(kind, 4)
    a, b = generate_layout(kind, 4), generate_layout(kind, 5)
    assert a.size != b.size or a.parts != b.parts


@pytest.mark.parametrize("kind", WORKSPACE_KINDS)
@pytest.mark.parametrize("seed", range(6))
def test_route_stays_clear_of_furniture_and_walls(kind, seed):
    layout = generate_layout(kind, seed)
    hx, hy = layout.size[0] / 2, layout.size[1] / 2
    for x, y, _ in waypoints(layout.subgoals, 0.05):
        assert abs(x) < hx - ROBOT_HALF_WIDTH and abs(y) < hy - ROBOT_HALF_WIDTH
        for x0, y0, x1, y1 in layout.obstacles:
            dx = max(x0 - x, 0.0, x - x1)
            dy = max(y0 - y, 0.0, y - y1)
            assert math.hypot(dx, dy) > ROBOT_HALF_WIDTH, (kind, seed, (x, y), (x0, y0, x1, y1))


def test_paper_preset_frame_counts_match_the_paper_range():
    cfg = sim_config("paper")
    for kind in WORKSPACE_KINDS:
        n = [len(waypoints(generate_layout(kind, s).subgoals, cfg.frame_spacing)) for s in range(4)]
        assert 80 <= min(n) and max(n) <= 320, (kind, n)


def test_waypoints_spacing_and_heading():
    w = waypoints(((0.0, 0.0), (1.0, 0.0), (1.0, 1.0)), 0.25)
    xy = np.array([p[:2] for p in w])
    assert np.allclose(np.hypot(*np.diff(xy[:4], axis=0).T), 0.25)
    assert w[0][2] == 0.0 and w[-1][2] == pytest.approx(math.pi / 2)
    assert len(waypoints(((0.0, 0.0), (10.0, 0.0)), 0.1, max_frames=7)) == 7
    with pytest.raises(ValueError):
        waypoints(((0.0, 0.0),), 0.1)
