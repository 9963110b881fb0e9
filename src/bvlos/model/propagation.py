"""Radio propagation formulas of the physical link model: path loss (free space, close-in), Friis received
power, the 3GPP vertical antenna pattern, and the ITU-R P.1410 line-of-sight probability.

Pure functions of arrays; [`bvlos.model.radio`][bvlos.model.radio] combines them into the link budget of each
(cube, tower) pair.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: Speed of light in vacuum, m/s.
SPEED_OF_LIGHT = 299_792_458.0


#: Close-in reference distance d0 of the path-loss model, metres.
REFERENCE_DISTANCE_M = 1.0


# -- path loss and received power ------------------------------------------------------------------------
def free_space_path_loss_db(distance_m: ArrayLike, frequency_mhz: ArrayLike) -> NDArray[np.float64]:
    """Free-space path loss ``20·log10(4π·d/λ)`` dB, ``λ = c/f``; distances in metres, frequencies in MHz."""
    d = np.asarray(distance_m, dtype=float)
    wavelength = SPEED_OF_LIGHT / (np.asarray(frequency_mhz, dtype=float) * 1e6)
    return 20.0 * np.log10(4.0 * np.pi * d / wavelength)


def path_loss_db(distance_m: ArrayLike, frequency_mhz: ArrayLike, exponent: float = 2.0) -> NDArray[np.float64]:
    """Close-in path loss ``FSPL(d0) + 10·n·log10(d/d0)`` dB with ``d0 = 1 m``.

    For ``n = 2`` this is the free-space loss at every distance. Distances below d0 are taken as d0 (the
    model does not hold in the antenna's near field).
    """
    d = np.maximum(np.asarray(distance_m, dtype=float), REFERENCE_DISTANCE_M)
    fspl_d0 = free_space_path_loss_db(REFERENCE_DISTANCE_M, frequency_mhz)
    return fspl_d0 + 10.0 * exponent * np.log10(d / REFERENCE_DISTANCE_M)


def friis_received_power_dbm(
    distance_m: ArrayLike,
    frequency_mhz: ArrayLike,
    tx_power_dbm: ArrayLike,
    tx_gain_dbi: ArrayLike,
    rx_gain_dbi: ArrayLike = 0.0,
    losses_db: ArrayLike = 0.0,
    exponent: float = 2.0,
) -> NDArray[np.float64]:
    """Received power ``P_t + G_t + G_r - L - PL_n(d)`` dBm, broadcast over the inputs.

    For ``exponent = 2`` this is Friis, ``P_r = P_t + G_t + G_r - L + 20·log10(λ/(4π·d))``; for another
    exponent n the close-in form ``PL = FSPL(1 m) + 10·n·log10(d / 1 m)``
    ([`path_loss_db`][bvlos.model.propagation.path_loss_db]).
    """
    gains = np.asarray(tx_power_dbm, dtype=float) + np.asarray(tx_gain_dbi, dtype=float)
    gains = gains + np.asarray(rx_gain_dbi, dtype=float) - np.asarray(losses_db, dtype=float)
    return gains - path_loss_db(distance_m, frequency_mhz, exponent)


def vertical_pattern_db(
    depression_deg: ArrayLike, downtilt_deg: float = 6.0, beamwidth_deg: float = 10.0, side_lobe_db: float = 20.0
) -> NDArray[np.float64]:
    """Vertical antenna pattern ``A_V = -min(12·((φ - tilt)/θ_3dB)², SLA_V)`` dB (≤ 0).

    ``φ``: depression angle of the receiver below the antenna's horizon, degrees (negative above it); 3GPP
    TR 36.814 Table A.2.1.1-2.
    """
    phi = np.asarray(depression_deg, dtype=float)
    return -np.minimum(12.0 * ((phi - downtilt_deg) / beamwidth_deg) ** 2, side_lobe_db)


def _p1410_table(h_tx: NDArray[np.float64], h_rx: NDArray[np.float64], n_max: int, gamma: float) -> NDArray:
    """float64 (C, n_max + 1): P_LoS of ITU-R P.1410 for N = 0..n_max buildings, per height pair (C,)."""
    out = np.ones((h_tx.size, n_max + 1))
    drop = (h_tx - h_rx)[:, None]
    for count in range(1, n_max + 1):
        i = np.arange(count, dtype=float)[None, :]
        height = h_tx[:, None] - (i + 0.5) * drop / count
        out[:, count] = np.prod(-np.expm1(-(height**2) / (2.0 * gamma**2)), axis=1)
    return out


def itu_los_table(h_tx_m: ArrayLike, h_rx_m: ArrayLike, n_max: int, height_scale_m: float) -> NDArray[np.float64]:
    """float64 (C, n_max + 1): [`itu_los_probability`][bvlos.model.propagation.itu_los_probability] for N = 0..n_max
    buildings, per pair of heights (C,).

    The same numbers as [`itu_los_probability`][bvlos.model.propagation.itu_los_probability] gives for one pair of
    heights (tables of its lookup).
    """
    h_tx = np.asarray(h_tx_m, dtype=float).reshape(-1)
    h_rx = np.asarray(h_rx_m, dtype=float).reshape(-1)
    return _p1410_table(h_tx, h_rx, int(n_max), float(height_scale_m))


def itu_los_probability(
    ground_m: ArrayLike,
    h_tx_m: ArrayLike,
    h_rx_m: ArrayLike,
    built_up_ratio: float,
    buildings_per_km2: float,
    height_scale_m: float,
) -> NDArray[np.float64]:
    """Line-of-sight probability of ITU-R P.1410-5 §2.1.5 between two heights over built-up ground.

    Parameters
    ----------
    ground_m
        float: ground distance between the terminals, metres.
    h_tx_m, h_rx_m
        float: heights of the two terminals above ground, metres (broadcast against ``ground_m``).
    built_up_ratio, buildings_per_km2, height_scale_m
        α, β and γ (the Rayleigh scale of building heights, metres).

    Returns
    -------
    float64 in [0, 1]: ``Π_{i<N} (1 - exp(-h_i²/(2γ²)))`` with ``N = floor(d_G·sqrt(α·β)/1000)`` and
    ``h_i = h_tx - (i+½)(h_tx - h_rx)/N``; 1 when no building lies in between.

    Notes
    -----
    It depends on the distance only through N, so one table over N is built per distinct pair of heights
    (``O(N_max²)`` each) and looked up per element.
    """
    ground = np.asarray(ground_m, dtype=float)
    h_tx, h_rx = np.broadcast_arrays(np.asarray(h_tx_m, dtype=float), np.asarray(h_rx_m, dtype=float))
    shape = np.broadcast_shapes(ground.shape, h_tx.shape)
    per_km = math.sqrt(built_up_ratio * buildings_per_km2)
    if per_km == 0 or height_scale_m <= 0:
        return np.ones(shape)
    count = np.floor(ground * (per_km / 1000.0)).astype(np.int64)
    n_max = int(count.max()) if count.size else 0
    if h_tx.ndim == 0:
        table = _p1410_table(h_tx.reshape(1), h_rx.reshape(1), n_max, height_scale_m)[0]
        return np.broadcast_to(table[count], shape).copy()
    tx_values, tx_index = np.unique(h_tx.reshape(-1), return_inverse=True)
    rx_values, rx_index = np.unique(h_rx.reshape(-1), return_inverse=True)
    combo, inverse = np.unique(tx_index.reshape(-1) * rx_values.size + rx_index.reshape(-1), return_inverse=True)
    table = _p1410_table(tx_values[combo // rx_values.size], rx_values[combo % rx_values.size], n_max, height_scale_m)
    return table[inverse.reshape(h_tx.shape), np.broadcast_to(count, h_tx.shape)].reshape(shape)
