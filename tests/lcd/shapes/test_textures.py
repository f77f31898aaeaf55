"""Textures: the workspaces' surfaces and the generic bank's balls, made from a generator."""

import numpy as np
import pytest

from lcd.shapes.textures import BALL_STYLES, GENERATORS, apple_skin, ball_texture, make_texture


@pytest.mark.parametrize("kind", GENERATORS)
def test_surface_textures(kind):
    a = make_texture(kind, np.random.default_rng(0), 32)
    assert a.shape == (32, 32, 3) and a.dtype == np.uint8
    assert np.array_equal(a, make_texture(kind, np.random.default_rng(0), 32))
    with pytest.raises(ValueError, match="unknown texture kind"):
        make_texture("marble", np.random.default_rng(0))


def test_ball_and_apple_textures():
    for style in BALL_STYLES:
        tex = ball_texture(style, np.random.default_rng(0))
        assert tex.dtype == np.uint8 and tex.ndim == 3 and tex.std() > 10  # a visible pattern
    with pytest.raises(ValueError, match="unknown ball style"):
        ball_texture("rugby", np.random.default_rng(0))
    skin = apple_skin((0.8, 0.1, 0.1), np.random.default_rng(0))
    assert skin.shape == (64, 128, 3) and skin[..., 0].mean() > skin[..., 2].mean()
