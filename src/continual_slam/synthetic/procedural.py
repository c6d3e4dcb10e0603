"""Procedural texture primitives: lattice hashing, value noise and filtered pulse trains.

Every function is a pure function of surface coordinates (metres), so a world point gets the same
value from every view. ``footprint_m`` is the size of one pixel on the surface: patterns finer
than a pixel are averaged out as a camera would integrate them, rather than aliased (aliasing
would make the same point flicker between views and break photometric consistency).
"""

from __future__ import annotations

import numpy as np

_MASK32 = 0xFFFFFFFF


def hash_unit(ia: np.ndarray, ib: np.ndarray, seed: int) -> np.ndarray:
    """A pseudo-random float32 in [0, 1) per integer lattice point (ia, ib), same shapes."""
    h = (ia.astype(np.int64) * 374761393 + ib.astype(np.int64) * 668265263) & _MASK32
    h = (h + (seed * 2654435761 & _MASK32)) & _MASK32
    h = ((h ^ (h >> 13)) * 1274126177) & _MASK32
    h = h ^ (h >> 16)
    return ((h & 0xFFFFFF).astype(np.float32)) * np.float32(1.0 / 16777216.0)


def band_limit(footprint_m: np.ndarray, period_m: float | np.ndarray) -> np.ndarray:
    """Amplitude left of a pattern of ``period_m`` seen with pixels of ``footprint_m``."""
    ratio = footprint_m / np.asarray(period_m, np.float32)
    return np.exp(np.float32(-6.0) * ratio * ratio)


def value_noise(a: np.ndarray, b: np.ndarray, cell_m: float, seed: int) -> np.ndarray:
    """Smooth value noise in [0, 1] on a square lattice of ``cell_m``; a, b in metres."""
    sa, sb = a / np.float32(cell_m), b / np.float32(cell_m)
    fa, fb = np.floor(sa), np.floor(sb)
    ta, tb = sa - fa, sb - fb
    ta = ta * ta * (3.0 - 2.0 * ta)
    tb = tb * tb * (3.0 - 2.0 * tb)
    ia, ib = fa.astype(np.int64), fb.astype(np.int64)
    v00 = hash_unit(ia, ib, seed)
    v10 = hash_unit(ia + 1, ib, seed)
    v01 = hash_unit(ia, ib + 1, seed)
    v11 = hash_unit(ia + 1, ib + 1, seed)
    bottom = v00 + (v10 - v00) * ta
    top = v01 + (v11 - v01) * ta
    return bottom + (top - bottom) * tb


def fractal_noise(
    a: np.ndarray,
    b: np.ndarray,
    footprint_m: np.ndarray,
    cell_m: float,
    octaves: int,
    seed: int,
) -> np.ndarray:
    """Zero-mean multi-octave noise, roughly in [-0.5, 0.5], band-limited to the footprint.

    Octave k has cells of ``cell_m / 2**k`` and amplitude ``2**-k``.
    """
    total = np.zeros_like(a)
    amplitude, cell = 1.0, cell_m
    norm = 0.0
    for octave in range(octaves):
        weight = np.float32(amplitude) * band_limit(footprint_m, 2.0 * cell)
        total += weight * (value_noise(a, b, cell, seed + 101 * octave) - np.float32(0.5))
        norm += amplitude
        amplitude *= 0.5
        cell *= 0.5
    return total / np.float32(norm)


def pulse_train(x: np.ndarray, low: float, high: float, width: np.ndarray) -> np.ndarray:
    """Box-filtered periodic pulse: 1 on [low, high) of every unit period, 0 elsewhere.

    x and width (the filter width) are in periods; the result is the exact average of the pulse
    over [x - width / 2, x + width / 2], so it tends to the duty cycle for wide filters.
    """
    width = np.maximum(width, np.float32(1e-3))
    duty = np.float32(high - low)

    def integral(t: np.ndarray) -> np.ndarray:
        whole = np.floor(t)
        return whole * duty + np.clip(t - whole, low, high) - np.float32(low)

    return (integral(x + 0.5 * width) - integral(x - 0.5 * width)) / width


def box_window(
    u: np.ndarray,
    v: np.ndarray,
    u_range: tuple[float, float],
    v_range: tuple[float, float],
    width_u: np.ndarray,
    width_v: np.ndarray,
) -> np.ndarray:
    """Filtered periodic rectangle (windows, tiles): u, v in periods, ranges within [0, 1]."""
    return pulse_train(u, *u_range, width_u) * pulse_train(v, *v_range, width_v)
