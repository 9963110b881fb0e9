"""Transmitters: the radio profile of every tower (power, gain, carrier, antenna height) by radio type.

Defaults per radio type are typical macro-cell values (FIELD.md): LTE 46 dBm, 15 dBi, 1800 MHz, 30 m;
NR 46 dBm, 17 dBi, 3500 MHz, 25 m; GSM and UMTS 43 dBm, 15 dBi, 900 / 2100 MHz, 30 m. The reference-signal
offset turns the total transmit power into the power of the reference signal a receiver measures (LTE:
10·log10(1200 subcarriers) dB), so that received powers compare with an RSRP sensitivity.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray

from bvlos.config.parameters import RADIO_PREFERENCE, RADIO_PROFILES, RadioProfile
from bvlos.errors import InputError

log = logging.getLogger(__name__)


_TX_FIELDS = (
    "tx_power_dbm",
    "antenna_gain_dbi",
    "frequency_mhz",
    "antenna_height_m",
    "reference_offset_db",
    "noise_dbm",
    "sinr_threshold_db",
)


@dataclass(frozen=True)
class Transmitters:
    """The transmitter of every tower, arrays of shape (T,) aligned with the towers.

    Attributes
    ----------
    tx_power_dbm, antenna_gain_dbi, frequency_mhz, antenna_height_m, reference_offset_db, noise_dbm,
    sinr_threshold_db
        float64 (T,): the [`RadioProfile`][bvlos.config.parameters.RadioProfile] fields of each tower (dBm, dBi, MHz,
        metres, dB).
    carrier
        int64 (T,): towers with the same carrier interfere with each other (``[link] model = "3gpp"``); by
        default the carrier frequency in kHz. Give one value per operator and band when the sources tell
        the operators apart, since different operators do not share a carrier
        ([`transmitters_from_towers`][bvlos.model.transmitters.transmitters_from_towers] does).
    radio
        the radio type of each tower (empty when not from a profile).
    azimuth_deg
        float64 (T, S) or None: the sector azimuths of each tower (boresight, degrees clockwise from north), S the
        most sectors of any tower, NaN-padded; a row of NaN is an omnidirectional site. None: no tower has any.
    downtilt_deg
        float64 (T,) or None: the downtilt of each tower below the horizon, degrees; NaN (or None for every tower)
        is the link model's default.
    """

    tx_power_dbm: NDArray[np.float64]
    antenna_gain_dbi: NDArray[np.float64]
    frequency_mhz: NDArray[np.float64]
    antenna_height_m: NDArray[np.float64]
    reference_offset_db: NDArray[np.float64]
    noise_dbm: NDArray[np.float64]
    sinr_threshold_db: NDArray[np.float64]
    carrier: NDArray[np.int64] | None = None
    radio: tuple[str, ...] = field(default=())
    azimuth_deg: NDArray[np.float64] | None = None
    downtilt_deg: NDArray[np.float64] | None = None

    def __post_init__(self) -> None:
        shapes = {np.shape(getattr(self, k)) for k in _TX_FIELDS}
        for name in ("carrier", "downtilt_deg"):
            if getattr(self, name) is not None:
                shapes.add(np.shape(getattr(self, name)))
        if len(shapes) != 1 or len(next(iter(shapes))) != 1:
            raise ValueError(f"transmitters: every array must have the same shape (T,); got {sorted(shapes)}")
        azimuth = self.azimuth_deg
        if azimuth is not None and (np.ndim(azimuth) != 2 or np.shape(azimuth)[0] != next(iter(shapes))[0]):
            raise ValueError(f"transmitters: azimuth_deg must have the shape (T, S); got {np.shape(azimuth)}")
        if self.carrier is None:
            khz = np.rint(np.asarray(self.frequency_mhz, dtype=float) * 1000.0).astype(np.int64)
            object.__setattr__(self, "carrier", khz)

    def __len__(self) -> int:
        return int(np.size(self.tx_power_dbm))

    @classmethod
    def from_profiles(cls, profiles: Sequence[RadioProfile], radio: Sequence[str] = ()) -> Transmitters:
        """One transmitter per profile."""
        cols = {k: np.array([getattr(p, k) for p in profiles], dtype=np.float64).reshape(-1) for k in _TX_FIELDS}
        return cls(**cols, radio=tuple(radio))  # type: ignore[arg-type]

    @classmethod
    def paper(cls, n_towers: int, cell_size: float) -> Transmitters:
        """Transmitters of the paper preset: LTE profiles with every antenna at height ℓ (the tower at level 1).

        The powers do not matter to the paper's normalised reliability.
        """
        return cls.from_profiles([RADIO_PROFILES["LTE"]] * n_towers, ("LTE",) * n_towers).with_antenna_height(
            float(cell_size)
        )

    def with_antenna_height(self, antenna_height_m: ArrayLike) -> Transmitters:
        """A copy with the antenna heights replaced (float, scalar or (T,), metres above ground)."""
        height = np.broadcast_to(np.asarray(antenna_height_m, dtype=np.float64), (len(self),)).copy()
        return replace(self, antenna_height_m=height)

    def with_carrier(self, carrier: ArrayLike) -> Transmitters:
        """A copy with the carrier groups replaced (int (T,))."""
        return replace(self, carrier=np.asarray(carrier, dtype=np.int64).reshape(-1))


def transmitters_from_radio(
    radio: Sequence[str] | ArrayLike,
    profiles: Mapping[str, RadioProfile] = RADIO_PROFILES,
    *,
    preference: Sequence[str] = RADIO_PREFERENCE,
    default: str = "LTE",
) -> Transmitters:
    """Transmitters of towers from their ``radio`` values (the ``Towers.table["radio"]`` column).

    Parameters
    ----------
    radio
        str (T,): one radio type per tower, or several joined by commas (a tower merged from rows of several
        types, e.g. ``"GSM,LTE"``); case is ignored.
    profiles
        the profile of each radio type.
    preference
        a merged tower uses the first type of this list it has (by default LTE, the drone modem's choice);
        types of ``profiles`` not in the list come after it.
    default
        the type of towers with none of the types of ``profiles`` (empty or unknown values); counted in the
        log.

    Notes
    -----
    One pass per distinct ``radio`` value, not per tower (the profiles' arrays are indexed by value).
    """
    by_upper = {k.upper(): v for k, v in profiles.items()}
    if default.upper() not in by_upper:
        raise InputError(f"default radio {default!r} has no profile; profiles are {', '.join(profiles)}")
    order = [p.upper() for p in preference if p.upper() in by_upper]
    order += [k for k in by_upper if k not in order]
    values = pd.Series(np.asarray(radio, dtype=object).reshape(-1), dtype=object)
    if values.size == 0:
        return Transmitters.from_profiles([])
    inverse, unique = pd.factorize(values.where(values.notna(), "").astype(str))  # None and NaN: ""
    chosen, n_default = [], 0
    for i, value in enumerate(unique):
        have = {s.strip().upper() for s in value.split(",") if s.strip()}
        pick = next((t for t in order if t in have), None)
        if pick is None:
            pick = default.upper()
            n_default += int(np.sum(inverse == i))
        chosen.append(pick)
    if n_default:
        log.info("%s towers have no known radio type; they use the %s profile", f"{n_default:,}", default)
    per_value = Transmitters.from_profiles([by_upper[t] for t in chosen])  # one profile per distinct value
    cols = {k: getattr(per_value, k)[inverse] for k in _TX_FIELDS}
    return Transmitters(**cols, radio=tuple(np.array(chosen, dtype=object)[inverse].tolist()))


def sector_azimuths(azimuths: Sequence[object]) -> NDArray[np.float64] | None:
    """The (T, S) NaN-padded array of per-tower sector azimuths, None when no tower has any.

    Parameters
    ----------
    azimuths
        (T,): per tower a sequence of azimuths (degrees), empty (or None) for an omnidirectional site.
    """

    def given(a: object) -> bool:
        return a is not None and not (isinstance(a, float) and math.isnan(a)) and len(a) > 0  # type: ignore[arg-type]

    if not any(given(a) for a in azimuths):  # the common case, no sectors: no lists built
        return None
    lists: list[list[float]] = [[float(v) for v in a] if given(a) else [] for a in azimuths]  # type: ignore[attr-defined]
    width = max(len(a) for a in lists)
    out = np.full((len(lists), width), np.nan)
    for i, a in enumerate(lists):
        out[i, : len(a)] = np.asarray(a, dtype=np.float64)
    return out


def transmitters_from_towers(
    table: pd.DataFrame,
    profiles: Mapping[str, RadioProfile] = RADIO_PROFILES,
    *,
    preference: Sequence[str] = RADIO_PREFERENCE,
    default: str = "LTE",
) -> Transmitters:
    """Transmitters of towers from their table ([`Towers.table`][bvlos.ingest.towers.Towers]).

    The profile of each tower's ``radio``
    ([`transmitters_from_radio`][bvlos.model.transmitters.transmitters_from_radio], same parameters), then, per
    tower, what its sources give: ``power_dbm`` replaces the transmit power and ``height_m`` the antenna height
    where they are not NaN; ``carrier`` (an id per operator, radio and band) replaces the frequency-kHz default
    where it is not negative (-1: a tower merged from several carriers keeps the kHz); ``azimuths_deg`` (lists)
    becomes [`Transmitters.azimuth_deg`][bvlos.model.transmitters.Transmitters] and
    ``downtilt_deg`` the downtilts. A column the table lacks is taken as unknown.
    """
    tx = transmitters_from_radio(table["radio"], profiles, preference=preference, default=default)
    k = len(tx)

    def numbers(name: str) -> NDArray[np.float64]:
        return table[name].to_numpy(dtype=np.float64) if name in table else np.full(k, np.nan)

    power, height, tilt = numbers("power_dbm"), numbers("height_m"), numbers("downtilt_deg")
    carrier = np.asarray(tx.carrier, dtype=np.int64).copy()
    if "carrier" in table:
        ids = table["carrier"].to_numpy(dtype=np.int64)
        carrier[ids >= 0] = ids[ids >= 0]
    given = np.isfinite(power).sum(), np.isfinite(height).sum(), np.isfinite(tilt).sum()
    if any(given):
        log.info("towers from the sources: %s powers, %s antenna heights, %s downtilts", *(f"{g:,}" for g in given))
    return replace(
        tx,
        tx_power_dbm=np.where(np.isfinite(power), power, tx.tx_power_dbm),
        antenna_height_m=np.where(np.isfinite(height), height, tx.antenna_height_m),
        carrier=carrier,
        azimuth_deg=sector_azimuths(table["azimuths_deg"].tolist()) if "azimuths_deg" in table else None,
        downtilt_deg=tilt if np.isfinite(tilt).any() else None,
    )
