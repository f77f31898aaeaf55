"""Parts: the shapes they take, checked sizes, extents; quaternions and colours."""

import math

import numpy as np
import pytest

from lcd.shapes.meshes import ellipsoid
from lcd.shapes.parts import Part, bounding_sphere, hsv, quat_axis_angle, quat_mul, rotate, yaw_quaternion


def test_bad_parts_are_refused():
    with pytest.raises(ValueError, match="shape must be one of"):
        Part("cone", (0.1,))
    with pytest.raises(ValueError, match="needs a mesh"):
        Part("mesh", ())
    with pytest.raises(ValueError, match="radius > 0"):
        Part("cylinder", (0.0, 0.1))
    with pytest.raises(ValueError, match="positive half extents"):
        Part("cuboid", (0.1, 0.0, 0.1))


def test_extents_hold_the_part():
    assert Part("sphere", (0.2,)).extent() == 0.2
    assert Part("box", (0.3, 0.4, 0.0 + 1e-9)).extent() == pytest.approx(0.5)
    assert Part("cylinder", (0.3, 0.8)).extent() == pytest.approx(0.5)
    assert Part("capsule", (0.1, 0.4)).extent() == pytest.approx(0.3)
    assert Part("mesh", (), mesh=ellipsoid((0.1, 0.2, 0.3))).extent() == pytest.approx(0.3)
    centre, radius = bounding_sphere([Part("sphere", (0.1,), (1.0, 0.0, 0.0)), Part("sphere", (0.1,))])
    assert np.allclose(centre, [0.5, 0.0, 0.0]) and radius == pytest.approx(0.6)


def test_quaternions():
    q = quat_axis_angle((0, 0, 1), math.pi / 2)
    assert np.allclose(q, yaw_quaternion(math.pi / 2))
    assert np.allclose(rotate(q, np.array([1.0, 0.0, 0.0])), [0.0, 1.0, 0.0])
    assert np.allclose(rotate(quat_mul(q, q), np.array([1.0, 0.0, 0.0])), [-1.0, 0.0, 0.0])
    assert hsv(1.25, 2.0, -1.0) == (0.0, 0.0, 0.0, 1.0)
