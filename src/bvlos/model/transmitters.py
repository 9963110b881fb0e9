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
from dataclasses import dataclass, field

import numpy as np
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
        int64 (T,): towers with the same carrier interfere with each other (``reliability = "sinr"``); by
        default the carrier frequency in kHz. Give one value per operator and band when the sources tell
        the operators apart, since different operators do not share a carrier.
    radio
        the radio type of each tower (empty when not from a profile).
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

    def __post_init__(self) -> None:
        shapes = {np.shape(getattr(self, k)) for k in _TX_FIELDS}
        if self.carrier is not None:
            shapes.add(np.shape(self.carrier))
        if len(shapes) != 1 or len(next(iter(shapes))) != 1:
            raise ValueError(f"transmitters: every array must have the same shape (T,); got {sorted(shapes)}")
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
        cols = {k: getattr(self, k) for k in _TX_FIELDS}
        cols["antenna_height_m"] = height
        return Transmitters(**cols, carrier=self.carrier, radio=self.radio)

    def with_carrier(self, carrier: ArrayLike) -> Transmitters:
        """A copy with the carrier groups replaced (int (T,))."""
        cols = {k: getattr(self, k) for k in _TX_FIELDS}
        return Transmitters(**cols, carrier=np.asarray(carrier, dtype=np.int64).reshape(-1), radio=self.radio)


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
    One pass per distinct ``radio`` value, not per tower.
    """
    by_upper = {k.upper(): v for k, v in profiles.items()}
    if default.upper() not in by_upper:
        raise InputError(f"default radio {default!r} has no profile; profiles are {', '.join(profiles)}")
    order = [p.upper() for p in preference if p.upper() in by_upper]
    order += [k for k in by_upper if k not in order]
    values = np.asarray(radio, dtype=object).reshape(-1)
    keys = np.array(["" if v is None or (isinstance(v, float) and math.isnan(v)) else str(v) for v in values], str)
    if keys.size == 0:
        return Transmitters.from_profiles([])
    unique, inverse = np.unique(keys, return_inverse=True)
    inverse = inverse.reshape(-1)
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
    names = [chosen[i] for i in inverse]
    return Transmitters.from_profiles([by_upper[t] for t in names], radio=names)
