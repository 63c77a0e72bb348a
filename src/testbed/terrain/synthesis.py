"""Synthetic terrain: fractional Brownian surfaces and artificial feature maps (mesas, pits)."""

from __future__ import annotations

import math

import numpy as np

from testbed.scenario.spec import FbmSpec, Feature


def fbm_surface(shape: tuple[int, int], dx: float, dy: float, spec: FbmSpec) -> np.ndarray:
    """Fractional Brownian surface by spectral synthesis.

    White Gaussian noise is filtered in the Fourier domain with amplitude ``|k|^-(H+1)``
    (power spectrum ``|k|^-(2H+2)``), then scaled to the requested peak-to-peak relief with
    its minimum at 0.

    Args:
        shape: (ny, nx).
        dx: Cell size along x in [m].
        dy: Cell size along y in [m].
        spec: Seed, Hurst exponent, relief in [m] and optional short-wavelength cutoff in [m].

    Returns:
        (ny, nx) elevation in [m].
    """
    ny, nx = shape
    rng = np.random.default_rng(spec.seed)
    noise = rng.standard_normal((ny, nx))
    ky = np.fft.fftfreq(ny, d=dy)[:, None]
    kx = np.fft.rfftfreq(nx, d=dx)[None, :]
    k = np.hypot(kx, ky)
    amp = np.zeros_like(k)
    nz = k > 0
    amp[nz] = k[nz] ** (-(spec.hurst + 1.0))
    if spec.cutoff_m > 0:
        amp[k > 1.0 / spec.cutoff_m] = 0.0
    surface = np.fft.irfft2(np.fft.rfft2(noise) * amp, s=(ny, nx))
    span = float(surface.max() - surface.min())
    if span == 0 or spec.relief_m == 0:
        return np.zeros((ny, nx))
    return (surface - surface.min()) * (spec.relief_m / span)


def _feature_profile(feature: Feature, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Height of one feature: flat top, cosine flank of width flank_m, zero outside."""
    cx, cy = feature.center
    if feature.shape == "disc":
        s = np.hypot(x - cx, y - cy) - feature.radius_m
    else:
        yaw = math.radians(feature.yaw_deg)
        u = (x - cx) * math.cos(yaw) + (y - cy) * math.sin(yaw)
        v = -(x - cx) * math.sin(yaw) + (y - cy) * math.cos(yaw)
        qx = np.abs(u) - feature.size_m[0] / 2
        qy = np.abs(v) - feature.size_m[1] / 2
        s = np.hypot(np.maximum(qx, 0), np.maximum(qy, 0)) + np.minimum(np.maximum(qx, qy), 0)
    with np.errstate(over="ignore"):  # a flank of a denormal width is a step
        t = np.clip(s / feature.flank_m, 0.0, 1.0)
    return feature.height_m * 0.5 * (1.0 + np.cos(math.pi * t))


def feature_surface(shape: tuple[int, int], dx: float, dy: float,
                    features: tuple[Feature, ...]) -> np.ndarray:
    """Raised (or sunken) features combined by maximum (minimum for negative heights)."""
    ny, nx = shape
    y, x = np.meshgrid(np.arange(ny) * dy, np.arange(nx) * dx, indexing="ij")
    up = np.zeros(shape)
    down = np.zeros(shape)
    for feature in features:
        profile = _feature_profile(feature, x, y)
        if feature.height_m >= 0:
            np.maximum(up, profile, out=up)
        else:
            np.minimum(down, profile, out=down)
    return up + down
