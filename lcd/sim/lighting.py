"""Lighting of a drive and the camera's sensor response, both drawn per round."""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from functools import cached_property

import cv2
import numpy as np

from lcd.sim.config import SimConfig
from lcd.sim.world import Lighting

# Approximate sRGB of a blackbody (normalised to the brightest channel), after
# Mitchell Charity's table "What color is a blackbody?" (vendian.org), 10 deg CMFs.
_BLACKBODY = (
    (2500.0, (1.000, 0.624, 0.322)),
    (3000.0, (1.000, 0.706, 0.420)),
    (3500.0, (1.000, 0.769, 0.537)),
    (4000.0, (1.000, 0.820, 0.639)),
    (5000.0, (1.000, 0.894, 0.808)),
    (6000.0, (1.000, 0.953, 0.937)),
    (6500.0, (1.000, 0.976, 0.992)),
    (7000.0, (0.961, 0.953, 1.000)),
)


_TEMPS = np.array([t for t, _ in _BLACKBODY])
_CHANNELS = [np.ascontiguousarray(c) for c in np.array([c for _, c in _BLACKBODY]).T]


def colour_temperature_rgb(kelvin: float) -> tuple[float, float, float]:
    """Light colour (RGB in [0, 1]) of a colour temperature in kelvin, 2500-7000 K."""
    k = min(max(float(kelvin), _BLACKBODY[0][0]), _BLACKBODY[-1][0])
    r, g, b = (float(np.interp(k, _TEMPS, channel)) for channel in _CHANNELS)
    return (r, g, b)


def _normal_quantiles() -> np.ndarray:
    from statistics import NormalDist

    nd = NormalDist()
    return np.array([nd.inv_cdf((i + 0.5) / 256.0) for i in range(256)], dtype=np.float32)


# 256 equally likely values of a standard normal (its mid-quantiles): one random
# byte picks one, about ten times cheaper than drawing a float normal per pixel.
_QUANTILES = _normal_quantiles()
_LEVELS = np.arange(256, dtype=np.float64)  # the 8-bit levels, for the gain table


@dataclass(frozen=True)
class Sensor:
    """Per-drive camera response: exposure gain and read noise (8-bit levels).

    The noise is Gaussian with std ``noise_std``, quantised to whole levels as
    an 8-bit sensor records it, drawn as 256 equiprobable quantiles (tails cut
    at 2.9 std).
    """

    gain: float
    noise_std: float

    @cached_property
    def _gain_lut(self) -> np.ndarray:
        gained = np.rint(_LEVELS * self.gain)
        return np.minimum(np.maximum(gained, 0.0, out=gained), 255.0, out=gained).astype(np.uint8)

    @cached_property
    def _noise_luts(self) -> tuple[np.ndarray, np.ndarray]:
        """The noise of each random byte as two uint8 tables: its positive part and its negative part."""
        levels = np.rint(_QUANTILES * self.noise_std).astype(np.int16)
        return np.maximum(levels, 0).astype(np.uint8), np.maximum(-levels, 0).astype(np.uint8)

    def apply(self, rgb: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """The noisy uint8 image the camera records of the rendered ``rgb`` (H, W, 3).

        A stack of frames (N, H, W, 3) takes the same noise as its frames one
        after the other.
        """
        shape = rgb.shape
        rgb = np.ascontiguousarray(rgb).reshape(-1, shape[-2], shape[-1])  # cv2 takes up to three axes
        if not self.noise_std > 0:
            return cv2.LUT(rgb, self._gain_lut).reshape(shape)
        draws = random_bytes(rng, rgb.size).reshape(rgb.shape)
        up, down = self._noise_luts
        # saturate(gained + noise) in uint8: a pixel's noise is all up or all down, so adding its
        # positive part and then subtracting its negative part (each saturating) is the same
        gained = cv2.add(cv2.LUT(rgb, self._gain_lut), cv2.LUT(draws, up))
        return cv2.subtract(gained, cv2.LUT(draws, down)).reshape(shape)


def random_bytes(rng: np.random.Generator, n: int) -> np.ndarray:
    """``rng.bytes(n)`` as a uint8 array; ``rng`` then draws what it would after ``rng.bytes(n)``.

    ``Generator.bytes`` draws ``n / 4`` 32-bit words, which PCG64 (every
    ``child_rng``) takes as the low then the high half of successive 64-bit
    outputs: for ``n`` a multiple of 8 and no half word pending, the bytes are
    those outputs in little-endian order, read here without the three copies
    ``bytes`` makes.
    """
    bits = rng.bit_generator
    if (
        n % 8 == 0
        and sys.byteorder == "little"
        and type(bits) is np.random.PCG64
        and not bits.state["has_uint32"]
    ):
        return bits.random_raw(n // 8).view(np.uint8)
    return np.frombuffer(rng.bytes(n), dtype=np.uint8)


def sample_lighting(cfg: SimConfig, rng: np.random.Generator) -> tuple[Lighting, Sensor]:
    """Light direction, ambient/diffuse/specular strength, colour temperature, and sensor of one drive."""
    azimuth = rng.uniform(0.0, 2.0 * math.pi)
    elevation = rng.uniform(math.radians(35.0), math.radians(80.0))
    direction = (
        math.cos(elevation) * math.cos(azimuth),
        math.cos(elevation) * math.sin(azimuth),
        math.sin(elevation),
    )
    light = Lighting(
        direction=direction,
        colour=colour_temperature_rgb(rng.uniform(*cfg.colour_temperature_range)),
        ambient=float(rng.uniform(0.45, 0.7)),
        diffuse=float(rng.uniform(0.3, 0.55)),
        specular=float(rng.uniform(0.0, 0.1)),
    )
    sensor = Sensor(
        gain=float(rng.uniform(*cfg.gain_range)), noise_std=float(rng.uniform(*cfg.noise_std_range))
    )
    return light, sensor
