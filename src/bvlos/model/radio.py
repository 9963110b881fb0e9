"""Physical link model: received power in dBm, receiver sensitivity, antenna heights (beyond the paper).

The paper preset ([model §3][model-link], [`bvlos.model.link`][bvlos.model.link]) stays the default of the project; this
module is
the ``[link] model = "physical"`` option. For a drone in cell ``c = (x_c, y_c, z_c)`` and a tower ``t`` at
ground cell ``(x_t, y_t)`` whose antenna is ``h_t`` metres above ground:

- ground distance ``d_G = ℓ·sqrt(Δx² + Δy²)``, height difference ``Δh = z_c·ℓ - h_t``, slant distance
  ``d_S = sqrt(d_G² + Δh²)``, metres (the drone flies at the nominal altitude ``a(z) = z·ℓ``);
- line of sight: ``P_LoS`` from ITU-R P.1410 building statistics for the two terminal heights
  (``line_of_sight = "itu_p1410"``), from the Al-Hourani S-curve of the elevation angle (``"al_hourani"``),
  or 0/1 from the obstacle layer (``"obstacles"``, [`bvlos.model.viewshed`][bvlos.model.viewshed]);
- received power of the reference signal the receiver measures (RSRP for LTE, SS-RSRP for NR, CPICH RSCP
  for UMTS, RxLev for GSM), in dBm, in the LoS and in the NLoS state::

      P_r = P_t - O_ref + G_t + A_V(φ) + G_r - L_sys - PL_n(d_S) - η_LoS|NLoS

  with ``O_ref`` the offset from the total transmit power to that reference signal (`RadioProfile`),
  ``A_V`` the vertical antenna pattern (dB ≤ 0), ``L_sys`` cable/body losses, ``PL_n`` the close-in
  path loss of exponent n (Friis for n = 2) and ``η`` the Al-Hourani mean excess path loss;
- expected received power ``P̄_r = P_LoS·P_r,LoS + (1 - P_LoS)·P_r,NLoS`` (a dB average, as Al-Hourani's
  mean path loss): it ranks the towers of a cell (the ``max_towers`` strongest are kept, as a UE selects
  the strongest RSRP) and decides visibility (``P̄_r ≥ sensitivity`` and ``P_LoS ≥ min_los_probability``
  within ``max_range_m``);
- link reliability ``L = P_LoS·p_LoS + (1 - P_LoS)·p_NLoS`` with ``p`` a monotone map of the margin above the
  sensitivity: see [`PhysicalLink`][bvlos.config.parameters.PhysicalLink] ``reliability``. Interference is not
  modelled here: the 3GPP aerial model (``[link] model = "3gpp"``) computes the SINR.

Reduction to the paper preset
-----------------------------
``PhysicalLink.paper(environment)`` (visibility ``"square"``, reliability ``"normalised"``, Al-Hourani line
of sight with elevation reference ``"ground"``, no antenna pattern, no excess loss, every tower kept)
with every antenna at height ``ℓ`` (the tower at level 1,
[`Transmitters.paper`][bvlos.model.transmitters.Transmitters.paper]) gives the pairs of
[`bvlos.model.link.visible_pairs`][bvlos.model.link.visible_pairs] and the ``L`` of
[`bvlos.model.link.link_reliability`][bvlos.model.link.link_reliability] (tests/test_radio.py checks it to 1e-12 on
random boxes).

Pairs are ``(flat cell, tower)`` with the flat cell index ``(z-1)·m·n + y·n + x``;
[`bvlos.model.pairs`][bvlos.model.pairs] enumerates them (sorted by cell then tower, as
[`bvlos.plan.graph.build_graph`][bvlos.plan.graph.build_graph] takes them).

Use
---
::

    tx = transmitters_from_towers(towers.table)           # a RadioProfile per tower, the CSV's antennas
    tx = tx.with_antenna_height(antenna_heights(obstacles, col, row, tx.antenna_height_m))  # rooftops
    pairs = candidate_pairs(free, col, row, tx, cell_size, model, obstacles=obstacles)  # bvlos.model.pairs
    links = physical_link(shape3d, pairs.cell, pairs.tower, col, row, tx, cell_size, model, clear=pairs.clear)
    p_hsr = handover_success(links.power_dbm, model.sensitivity_dbm, handover)  # bvlos.model.handover
    graph = build_graph(shape3d, pairs.cell, pairs.tower, links.link, 1 - risk, handover_success=p_hsr)
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import expit, ndtr

from bvlos.config.parameters import PhysicalLink
from bvlos.errors import InputError
from bvlos.model.link import elevation_angle, los_probability, normalised_power
from bvlos.model.propagation import itu_los_probability, path_loss_db, vertical_pattern_db
from bvlos.model.transmitters import Transmitters

log = logging.getLogger(__name__)


# -- the link budget of pairs ----------------------------------------------------------------------------
@dataclass(frozen=True)
class PairLinks:
    """The physical link of (cell, tower) pairs, arrays of shape (P,).

    Attributes
    ----------
    power_los_dbm, power_nlos_dbm
        float64: received reference-signal power in the LoS and the NLoS state, dBm.
    power_dbm
        float64: expected power ``P̄_r = P_LoS·P_r,LoS + (1 - P_LoS)·P_r,NLoS``, dBm.
    p_los
        float64: probability of line of sight (0 or 1 under ``line_of_sight = "obstacles"``).
    link
        float64: link reliability L in [0, 1].
    usable
        bool: the visibility rule holds.
    """

    power_los_dbm: NDArray[np.float64]
    power_nlos_dbm: NDArray[np.float64]
    power_dbm: NDArray[np.float64]
    p_los: NDArray[np.float64]
    link: NDArray[np.float64]
    usable: NDArray[np.bool_]


@dataclass(frozen=True)
class TowerTx:
    """Per-pair (or one tower's) transmitter values, broadcastable against the geometry."""

    eirp: NDArray[np.float64] | float  # P_t - O_ref + G_t, dBm
    frequency: NDArray[np.float64] | float
    height: NDArray[np.float64] | float


def tx_of(transmitters: Transmitters, index: NDArray[np.int64] | int) -> TowerTx:
    eirp = transmitters.tx_power_dbm - transmitters.reference_offset_db + transmitters.antenna_gain_dbi
    return TowerTx(
        eirp=eirp[index],
        frequency=transmitters.frequency_mhz[index],
        height=transmitters.antenna_height_m[index],
    )


def received_power(
    g2: NDArray[np.float64],
    ground: NDArray[np.float64],
    altitude: NDArray[np.float64] | float,
    cell_size: float,
    tx: TowerTx,
    model: PhysicalLink,
    clear: NDArray[np.bool_] | None,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """(P_LoS, P_r,LoS, P_r,NLoS, P̄_r, d_S) elementwise; ``g2 = Δx² + Δy²`` (cells²), ``ground = ℓ·hypot(Δx, Δy)``.

    [`physical_link`][bvlos.model.radio.physical_link] and
    [`bvlos.model.enumeration.enumerate_pairs`][bvlos.model.enumeration.enumerate_pairs] both call this, so their
    numbers agree bit for bit.
    """
    dh = altitude - tx.height  # the drone is above the antenna when > 0
    slant = cell_size * np.sqrt(g2 + (dh / cell_size) ** 2)
    # elevation of the drone above the antenna's horizon, degrees (negative below it)
    angle = (
        elevation_angle(ground, dh)
        if model.antenna_pattern == "3gpp" or model.elevation_reference == "antenna"
        else None
    )
    if model.line_of_sight == "obstacles":
        if clear is None:
            raise ValueError('line_of_sight = "obstacles" needs the clear flags of bvlos.model.viewshed')
        p_los = np.where(clear, 1.0, 0.0) + np.zeros_like(ground)
    elif model.line_of_sight == "itu_p1410":
        p_los = itu_los_probability(ground, tx.height, altitude, *model.itu_abg)
    else:
        if model.elevation_reference == "ground" or angle is None:
            theta = elevation_angle(ground, altitude)
        else:
            theta = np.abs(angle)
        a, b = model.s_curve_ab
        p_los = los_probability(theta, a, b)
    base = tx.eirp + (model.rx_gain_dbi - model.losses_db) - path_loss_db(slant, tx.frequency, model.path_loss_exponent)
    if model.antenna_pattern == "3gpp":
        assert angle is not None
        base = base + vertical_pattern_db(-angle, model.downtilt_deg, model.vertical_beamwidth_deg, model.side_lobe_db)
    eta_los, eta_nlos = model.excess_db
    power_los = base - eta_los
    power_nlos = base - eta_nlos
    power = p_los * power_los + (1.0 - p_los) * power_nlos
    return p_los, power_los, power_nlos, power, slant


def usable_pairs(
    dx: NDArray[np.float64],
    dy: NDArray[np.float64],
    z: NDArray[np.float64] | float,
    ground: NDArray[np.float64],
    p_los: NDArray[np.float64],
    power: NDArray[np.float64],
    model: PhysicalLink,
) -> NDArray[np.bool_]:
    if model.visibility == "square":
        return (np.abs(dx) <= z) & (np.abs(dy) <= z)
    usable = (power >= model.sensitivity_dbm) & (p_los >= model.min_los_probability)
    if model.max_range_m is not None:
        usable &= ground <= model.max_range_m
    return usable


def check_towers(tower_col: ArrayLike, tower_row: ArrayLike, transmitters: Transmitters) -> tuple[NDArray, NDArray]:
    tc = np.asarray(tower_col, dtype=np.int64).reshape(-1)
    tr = np.asarray(tower_row, dtype=np.int64).reshape(-1)
    if tc.size != tr.size or tc.size != len(transmitters):
        raise InputError(
            f"towers: {tc.size} columns, {tr.size} rows and {len(transmitters)} transmitters; "
            f"they must be one per tower"
        )
    return tc, tr


#: Pairs per vectorised block of `physical_link` (bounds its temporary memory).
_BLOCK = 1 << 18


def physical_link(
    shape3d: tuple[int, int, int],
    cell: ArrayLike,
    tower: ArrayLike,
    tower_col: ArrayLike,
    tower_row: ArrayLike,
    transmitters: Transmitters,
    cell_size: float,
    model: PhysicalLink = PhysicalLink(),
    *,
    clear: ArrayLike | None = None,
) -> PairLinks:
    """The physical link of (cell, tower) pairs.

    Parameters
    ----------
    shape3d
        (h, m, n) of the box.
    cell, tower
        int (P,): flat cell index ``(z-1)·m·n + y·n + x`` and tower index of each pair.
    tower_col, tower_row
        int (T,): ground cell of each tower (may lie outside the box).
    transmitters
        the transmitter of each tower (T,).
    cell_size
        ℓ, metres.
    model
        the link parameters.
    clear
        bool (P,): the ray from the antenna clears the obstacle layer
        ([`bvlos.model.enumeration.Pairs.clear`][bvlos.model.enumeration.Pairs.clear], or
        [`bvlos.model.viewshed.line_of_sight`][bvlos.model.viewshed.line_of_sight]); needed
        when ``model.line_of_sight = "obstacles"``.

    Returns
    -------
    PairLinks
        float64 (P,) powers (dBm), P_LoS, L, and the bool (P,) visibility.

    Notes
    -----
    Vectorised in blocks of 2¹⁸ pairs; about 15 float64 temporaries per pair in a block.
    """
    h, m, n = shape3d
    tc, tr = check_towers(tower_col, tower_row, transmitters)
    cell = np.asarray(cell, dtype=np.int64).reshape(-1)
    tower = np.asarray(tower, dtype=np.int64).reshape(-1)
    n_pairs = cell.size
    if tower.size != n_pairs:
        raise ValueError(f"pairs: {n_pairs} cells but {tower.size} towers; they must be one per pair")
    clr = None
    if model.line_of_sight == "obstacles":
        if clear is None:
            raise ValueError('line_of_sight = "obstacles" needs clear= (Pairs.clear or viewshed.line_of_sight)')
        clr = np.asarray(clear, dtype=bool).reshape(-1)
        if clr.size != n_pairs:
            raise ValueError(f"clear has {clr.size} values for {n_pairs} pairs")
    out = {k: np.empty(n_pairs) for k in ("power_los_dbm", "power_nlos_dbm", "power_dbm", "p_los", "link")}
    usable = np.empty(n_pairs, dtype=bool)
    for lo in range(0, n_pairs, _BLOCK):
        s = slice(lo, min(lo + _BLOCK, n_pairs))
        c, t = cell[s], tower[s]
        x, y, z = c % n, (c // n) % m, c // (m * n) + 1
        dx = (x - tc[t]).astype(float)
        dy = (y - tr[t]).astype(float)
        zf = z.astype(float)
        g2 = dx**2 + dy**2
        ground = cell_size * np.hypot(dx, dy)
        tx = tx_of(transmitters, t)
        p_los, p_l, p_n, power, slant = received_power(
            g2, ground, zf * cell_size, cell_size, tx, model, None if clr is None else clr[s]
        )
        link = _reliability(p_los, p_l, p_n, slant, cell_size, model)
        out["power_los_dbm"][s], out["power_nlos_dbm"][s], out["power_dbm"][s] = p_l, p_n, power
        out["p_los"][s], out["link"][s] = p_los, link
        usable[s] = usable_pairs(dx, dy, zf, ground, p_los, power, model)
    return PairLinks(**out, usable=usable)


def _reliability(
    p_los: NDArray[np.float64],
    power_los: NDArray[np.float64],
    power_nlos: NDArray[np.float64],
    slant: NDArray[np.float64],
    cell_size: float,
    model: PhysicalLink,
) -> NDArray[np.float64]:
    """L of pairs; see [`PhysicalLink`][bvlos.config.parameters.PhysicalLink] ``reliability``."""
    margin = model.sensitivity_dbm + model.margin_db
    if model.reliability == "normalised":
        return p_los * normalised_power(slant, cell_size)
    if model.reliability == "logistic":
        s = model.scale_db
        return p_los * expit((power_los - margin) / s) + (1.0 - p_los) * expit((power_nlos - margin) / s)
    m_los = power_los - margin
    m_nlos = power_nlos - margin
    return p_los * ndtr(m_los / model.shadowing_los_db) + (1.0 - p_los) * ndtr(m_nlos / model.shadowing_nlos_db)
