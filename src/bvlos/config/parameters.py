"""Model parameters an area file sets, with their defaults: the configuration owns them, the stages read them.

- link environments of the Al-Hourani S-curve ([model §3][model-link]) and of ITU-R P.1410;
- the physical link model ([`PhysicalLink`][bvlos.config.parameters.PhysicalLink], formulas in
  [`bvlos.model.radio`][bvlos.model.radio]) and the transmitter of each radio type
  ([`RadioProfile`][bvlos.config.parameters.RadioProfile]);
- the handover model ([`Handover`][bvlos.config.parameters.Handover], formulas in
  [`bvlos.model.handover`][bvlos.model.handover]);
- the drone of the ground-risk model ([`DroneProfile`][bvlos.config.parameters.DroneProfile], [model §4][model-risk]);
- the objective weights ([`Objective`][bvlos.config.parameters.Objective], [model §5][model-graph]);
- defaults of the ingest stages (obstacle buffers, floor area per resident).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from bvlos.errors import Problem, raise_problems

#: Al-Hourani et al. 2014 S-curve parameters (α, β) by environment (docs/model.md §3).
ENVIRONMENTS: dict[str, tuple[float, float]] = {
    "suburban": (4.88, 0.43),
    "urban": (9.61, 0.16),
    "dense_urban": (12.08, 0.11),
    "highrise_urban": (27.23, 0.08),
}


#: ITU-R P.1410 (α, β buildings/km², γ m) of the four standard environments.
ITU_ENVIRONMENTS: dict[str, tuple[float, float, float]] = {
    "suburban": (0.1, 750.0, 8.0),
    "urban": (0.3, 500.0, 15.0),
    "dense_urban": (0.5, 300.0, 20.0),
    "highrise_urban": (0.5, 300.0, 50.0),
}


#: Mean excess path loss (η_LoS, η_NLoS) in dB over free space, Al-Hourani et al. 2014 (2 GHz), by
#: environment (FIELD.md).
EXCESS_LOSS: dict[str, tuple[float, float]] = {
    "suburban": (0.1, 21.0),
    "urban": (1.0, 20.0),
    "dense_urban": (1.6, 23.0),
    "highrise_urban": (2.3, 34.0),
}

#: The 3GPP TR 36.777 aerial scenarios of ``[link] model = "3gpp"``.
SCENARIOS: tuple[str, ...] = ("UMa-AV", "UMi-AV", "RMa-AV")

#: The scenario of ``model = "3gpp"`` when the area file names none, by environment.
SCENARIO_OF_ENVIRONMENT: dict[str, str] = {
    "suburban": "RMa-AV",
    "urban": "UMa-AV",
    "dense_urban": "UMa-AV",
    "highrise_urban": "UMa-AV",
}

#: Largest ground distance of each scenario's path-loss formulas (TR 36.777 Table B-2), metres.
SCENARIO_RANGE_M: dict[str, float] = {"UMa-AV": 4000.0, "UMi-AV": 4000.0, "RMa-AV": 10000.0}

#: Electrical downtilt of the sector arrays of each scenario when the towers give none, degrees (TR 36.777
#: calibration: 12° at 500 m (UMa) and 200 m (UMi) inter-site distance; 6° for the 1732 m of RMa).
SCENARIO_DOWNTILT_DEG: dict[str, float] = {"UMa-AV": 12.0, "UMi-AV": 12.0, "RMa-AV": 6.0}

#: Keys of the physical model that ``model = "3gpp"`` does not use (its channel, antennas and reliability are the
#: 3GPP ones).
NOT_3GPP_KEYS: tuple[str, ...] = (
    "itu_buildings", "s_curve", "excess_loss", "excess_loss_db", "elevation_reference", "path_loss_exponent",
    "antenna_pattern", "vertical_beamwidth_deg", "side_lobe_db", "visibility", "reliability", "scale_db",
    "shadowing_los_db", "shadowing_nlos_db",
)  # fmt: skip

_CHOICES: dict[str, tuple[str, ...]] = {
    "visibility": ("sensitivity", "square"),
    "reliability": ("shadowing", "logistic", "normalised"),
    "line_of_sight": ("itu_p1410", "al_hourani", "obstacles", "3gpp"),
    "elevation_reference": ("antenna", "ground"),
    "antenna_pattern": ("3gpp", "none"),
    "excess_loss": ("al_hourani", "none"),
}


@dataclass(frozen=True)
class PhysicalLink:
    """Parameters of the physical link model; the module docstring gives the formulas.

    Attributes
    ----------
    environment
        ``suburban``, ``urban``, ``dense_urban`` or ``highrise_urban``: its ITU-R P.1410 building statistics,
        Al-Hourani S-curve (a, b) and excess losses.
    itu_buildings
        ITU-R P.1410 (α, β buildings/km², γ metres) overriding the environment's, e.g. from
        [`bvlos.model.viewshed.BuildingStatistics`][bvlos.model.viewshed.BuildingStatistics] ``itu_parameters()``.
    s_curve
        (a, b) overriding the environment's S-curve, e.g. from
        [`bvlos.model.viewshed.fit_al_hourani`][bvlos.model.viewshed.fit_al_hourani].
    excess_loss
        ``"al_hourani"``: subtract the environment's mean excess path loss (η_LoS, η_NLoS) dB;
        ``"none"``: free space (η = 0) in both states.
    excess_loss_db
        (η_LoS, η_NLoS) dB overriding the environment's.
    line_of_sight
        ``"itu_p1410"``: the ray crosses ``N = floor(d_G·sqrt(α·β)/1000)`` buildings at ``d_i = (i+½)·d_G/N``
        whose heights are Rayleigh(γ), so ``P_LoS = Π_i (1 - exp(-h_i²/(2γ²)))`` with ``h_i`` the ray's
        height there (ITU-R P.1410-5 §2.1.5, the model the Al-Hourani S-curve was fitted to, for a ground
        terminal); it takes both heights into account, the antenna's and the drone's.
        ``"al_hourani"``: P_LoS from the S-curve of θ (``elevation_reference``); it assumes one end on the
        ground. ``"obstacles"``: P_LoS = 1 when the ray from the antenna clears the obstacle layer, else 0
        (needs the ``clear`` flags of [`bvlos.model.viewshed`][bvlos.model.viewshed]). In every case a link without line
        of sight is received at the NLoS power (diffraction, reflections), not lost.
    elevation_reference
        angle θ fed to the S-curve: ``"antenna"``: ``atan2(|a - h_t|, d_G)``, the elevation at which the lower
        end sees the upper one; ``"ground"``: the paper's ``atan2(a, d_G)``.
    rx_gain_dbi
        drone antenna gain, dBi (0: an omnidirectional whip).
    losses_db
        cable, feeder and body losses, dB.
    path_loss_exponent
        n of the close-in path loss ``FSPL(1 m) + 10·n·log10(d / 1 m)``; 2 is free space (Friis).
    antenna_pattern
        ``"3gpp"``: vertical pattern of the sector antenna, ``A_V = -min(12·((φ - tilt)/θ_3dB)², SLA_V)``
        dB with φ the depression angle of the drone below the antenna's horizon (3GPP TR 36.814 Table
        A.2.1.1-2, used by TR 36.777 for aerial UEs); a drone above the main lobe is served by side lobes,
        ``side_lobe_db`` down. Horizontally the drone is taken to be in the best sector (omni), since
        OpenCelliD gives no azimuths. ``"none"``: isotropic at ``antenna_gain_dbi``.
    downtilt_deg, vertical_beamwidth_deg, side_lobe_db
        tilt (degrees below the horizon), half-power beamwidth θ_3dB (degrees) and side-lobe level SLA_V
        (dB) of the vertical pattern.
    sensitivity_dbm
        required reference-signal power, dBm (FIELD.md: about -100 dBm RSRP; a service threshold, above the
        UE's reference sensitivity).
    min_los_probability
        a tower is visible only when P_LoS ≥ this.
    max_range_m
        towers farther than this ground distance are never visible, nor interfere (None: no limit); it
        bounds the cost.
    max_towers
        keep the k towers of largest expected power per cell (None: every visible tower).
    visibility
        ``"sensitivity"``: visible when ``P̄_r ≥ sensitivity_dbm``, ``P_LoS ≥ min_los_probability`` and
        ``d_G ≤ max_range_m``; ``"square"``: the paper's ``|Δx| ≤ z`` and ``|Δy| ≤ z``.
    reliability
        the map p from the power in a state to the probability that the link holds, increasing in the
        power:

        - ``"shadowing"``: ``p = Φ((P_r - sensitivity - margin_db)/σ)``, the probability that log-normal
          shadowing of σ dB (``shadowing_los_db``, ``shadowing_nlos_db``; 3GPP TR 38.901 UMa: 4 and 6 dB)
          leaves the power above the sensitivity plus margin;
        - ``"logistic"``: ``p = 1/(1 + exp(-(P_r - sensitivity - margin_db)/scale_db))``;
        - ``"normalised"``: the paper's ``L = P_LoS·(ℓ/max(d_S, ℓ))²`` (no dBm at all).
    margin_db, scale_db, shadowing_los_db, shadowing_nlos_db
        parameters of the maps above, dB.
    interference_load
        fraction of the time-frequency resources of the interfering cells that are busy, in [0, 1].
    scenario
        None: the model above. ``"UMa-AV"``, ``"UMi-AV"`` or ``"RMa-AV"``: the 3GPP aerial channel of
        [`bvlos.model.aerial`][bvlos.model.aerial] (``[link] model = "3gpp"``): TR 36.777 Annex B over TR 38.901,
        3GPP sector arrays, co-channel interference and ``L = P(SINR ≥ threshold + margin_db)``; it needs
        ``line_of_sight = "3gpp"`` (Table B-1) or ``"obstacles"`` (the serving pairs' rays over the obstacle layer)
        and ignores the keys of `NOT_3GPP_KEYS`.
    array_elements
        elements of the vertical sector array under a scenario (0.5 λ apart; 10: 18 dBi at boresight).
    interference_range_m
        towers farther than this ground distance from a cube add no interference under a scenario (the omitted
        power is bounded and logged by [`bvlos.model.aerial.aerial_links`][bvlos.model.aerial.aerial_links]).
    """

    environment: str = "urban"
    itu_buildings: tuple[float, float, float] | None = None
    s_curve: tuple[float, float] | None = None
    excess_loss: str = "al_hourani"
    excess_loss_db: tuple[float, float] | None = None
    line_of_sight: str = "itu_p1410"
    elevation_reference: str = "antenna"
    rx_gain_dbi: float = 0.0
    losses_db: float = 2.0
    path_loss_exponent: float = 2.0
    antenna_pattern: str = "3gpp"
    downtilt_deg: float = 6.0
    vertical_beamwidth_deg: float = 10.0
    side_lobe_db: float = 20.0
    sensitivity_dbm: float = -100.0
    min_los_probability: float = 0.0
    max_range_m: float | None = 5000.0
    max_towers: int | None = 8
    visibility: str = "sensitivity"
    reliability: str = "shadowing"
    margin_db: float = 3.0
    scale_db: float = 2.0
    shadowing_los_db: float = 4.0
    shadowing_nlos_db: float = 6.0
    interference_load: float = 0.5
    scenario: str | None = None
    array_elements: int = 10
    interference_range_m: float = 5000.0

    def __post_init__(self) -> None:
        raise_problems("link model: ", [*_choice_problems(self), *_override_problems(self), *_number_problems(self)])

    @classmethod
    def paper(cls, environment: str = "urban") -> PhysicalLink:
        """The parameters under which the model is the paper preset (with `Transmitters.paper`)."""
        return cls(
            environment=environment,
            excess_loss="none",
            line_of_sight="al_hourani",
            elevation_reference="ground",
            antenna_pattern="none",
            max_range_m=None,
            max_towers=None,
            visibility="square",
            reliability="normalised",
        )

    @classmethod
    def threegpp(cls, scenario: str = "UMa-AV", environment: str = "urban", **changes: object) -> PhysicalLink:
        """The parameters of ``[link] model = "3gpp"``: the scenario's tilt and range, no margin, k = 8."""
        tilt = SCENARIO_DOWNTILT_DEG.get(scenario, 12.0)
        reach = SCENARIO_RANGE_M.get(scenario, 4000.0)
        values: dict[str, object] = {
            "environment": environment, "scenario": scenario, "line_of_sight": "3gpp", "downtilt_deg": tilt,
            "max_range_m": reach, "interference_range_m": max(reach, 5000.0), "margin_db": 0.0,
        }  # fmt: skip
        values.update(changes)
        return cls(**values)  # type: ignore[arg-type]

    @property
    def s_curve_ab(self) -> tuple[float, float]:
        """(a, b) of the P_LoS S-curve in use."""
        if self.s_curve is not None:
            return float(self.s_curve[0]), float(self.s_curve[1])
        return ENVIRONMENTS[self.environment]

    @property
    def itu_abg(self) -> tuple[float, float, float]:
        """ITU-R P.1410 (α, β, γ) in use."""
        if self.itu_buildings is not None:
            a, b, g = self.itu_buildings
            return float(a), float(b), float(g)
        return ITU_ENVIRONMENTS[self.environment]

    @property
    def excess_db(self) -> tuple[float, float]:
        """(η_LoS, η_NLoS) dB in use."""
        if self.excess_loss == "none":
            return 0.0, 0.0
        if self.excess_loss_db is not None:
            return float(self.excess_loss_db[0]), float(self.excess_loss_db[1])
        return EXCESS_LOSS[self.environment]


def _choice_problems(link: PhysicalLink) -> list[Problem]:
    """The keys of [`PhysicalLink`][bvlos.config.parameters.PhysicalLink] that name a choice (`_CHOICES`, the
    environment) out of range."""
    problems = []
    for name, choices in _CHOICES.items():
        value = getattr(link, name)
        if value not in choices:
            problems.append(Problem(name, f"{name} = {value!r} is not one of {', '.join(map(repr, choices))}"))
    if link.scenario is not None and link.scenario not in SCENARIOS:
        problems.append(Problem("scenario", f"scenario = {link.scenario!r} is not one of {', '.join(SCENARIOS)}"))
    if link.scenario is None and link.line_of_sight == "3gpp":
        problems.append(
            Problem("line_of_sight", 'line_of_sight = "3gpp" (TR 36.777 Table B-1) goes with model = "3gpp" only')
        )
    if link.scenario is not None and link.line_of_sight not in ("3gpp", "obstacles"):
        problems.append(
            Problem(
                "line_of_sight",
                f'model = "3gpp" takes its line of sight from TR 36.777 Table B-1 ("3gpp") or from the obstacle layer '
                f'("obstacles"), not {link.line_of_sight!r}',
            )
        )
    if link.environment not in ENVIRONMENTS:
        problems.append(
            Problem("environment", f"environment = {link.environment!r} is not one of {', '.join(ENVIRONMENTS)}")
        )
    return problems


def _override_problems(link: PhysicalLink) -> list[Problem]:
    """The overrides of the environment's parameters (``itu_buildings``, ``s_curve``, ``excess_loss_db``) that are
    not what they must be."""
    problems = []
    if link.itu_buildings is not None:
        abg = tuple(link.itu_buildings)
        if len(abg) != 3 or not all(math.isfinite(float(v)) and float(v) >= 0 for v in abg) or abg[0] > 1:
            problems.append(
                Problem(
                    "itu_buildings",
                    f"itu_buildings = {link.itu_buildings!r} must be (α in [0, 1], β ≥ 0 per km², γ ≥ 0 m)",
                )
            )
    for name in ("s_curve", "excess_loss_db"):
        pair = getattr(link, name)
        if pair is not None and (len(pair) != 2 or not all(math.isfinite(float(v)) for v in pair)):
            problems.append(Problem(name, f"{name} = {pair!r} must be two finite numbers"))
        elif name == "s_curve" and pair is not None and not (pair[0] > 0 and pair[1] > 0):
            problems.append(Problem(name, f"s_curve = {pair!r} must be two positive numbers (a, b)"))
    return problems


def _number_problems(link: PhysicalLink) -> list[Problem]:
    """The numbers of [`PhysicalLink`][bvlos.config.parameters.PhysicalLink] out of their range."""
    problems = []
    for name in ("rx_gain_dbi", "losses_db", "downtilt_deg", "side_lobe_db", "sensitivity_dbm", "margin_db"):
        if not math.isfinite(getattr(link, name)):
            problems.append(Problem(name, f"{name} = {getattr(link, name)} must be a finite number"))
    for name in ("path_loss_exponent", "vertical_beamwidth_deg", "scale_db", "shadowing_los_db", "shadowing_nlos_db"):
        if not (getattr(link, name) > 0 and math.isfinite(getattr(link, name))):
            problems.append(Problem(name, f"{name} = {getattr(link, name)} must be a positive number"))
    for name in ("min_los_probability", "interference_load"):
        if not (0.0 <= getattr(link, name) <= 1.0):
            problems.append(Problem(name, f"{name} = {getattr(link, name)} must lie in [0, 1]"))
    if link.max_range_m is not None and not (link.max_range_m > 0 and math.isfinite(link.max_range_m)):
        problems.append(
            Problem("max_range_m", f"max_range_m = {link.max_range_m} must be a positive number of metres or None")
        )
    if not (link.interference_range_m > 0 and math.isfinite(link.interference_range_m)):
        problems.append(
            Problem("interference_range_m", f"interference_range_m = {link.interference_range_m} must be a positive "
                    "number of metres")
        )  # fmt: skip
    if int(link.array_elements) != link.array_elements or not 1 <= link.array_elements <= 64:
        problems.append(
            Problem("array_elements", f"array_elements = {link.array_elements} must be a whole number in 1..64")
        )
    if link.max_towers is not None and (int(link.max_towers) != link.max_towers or link.max_towers < 1):
        problems.append(
            Problem("max_towers", f"max_towers = {link.max_towers} must be a whole number ≥ 1 or None (every tower)")
        )
    return problems


def thermal_noise_dbm(bandwidth_hz: float, noise_figure_db: float = 9.0) -> float:
    """Receiver noise ``-174 dBm/Hz + 10·log10(B) + NF`` in dBm (290 K)."""
    return -174.0 + 10.0 * math.log10(bandwidth_hz) + noise_figure_db


@dataclass(frozen=True)
class RadioProfile:
    """The transmitter of one radio type (a macro cell site), and what its receiver measures.

    Attributes
    ----------
    tx_power_dbm
        total transmit power at the antenna port, dBm (FIELD.md: LTE macro 43-46 dBm).
    antenna_gain_dbi
        boresight gain of the sector antenna, dBi (FIELD.md: 15-18 dBi).
    frequency_mhz
        carrier frequency, MHz.
    antenna_height_m
        antenna height above ground, metres (FIELD.md: sites 25-40 m high).
    reference_offset_db
        dB from the total transmit power to the power of the reference signal the receiver measures and
        the sensitivity is stated in: LTE RSRP is per resource element, ``10·log10(12·N_RB)`` below the
        total (30.8 dB for 20 MHz, 100 RB); NR SS-RSRP likewise (35.2 dB for 100 MHz at 30 kHz, 273 RB);
        UMTS RSCP is the CPICH, about 10 % of the power (10 dB); GSM RxLev is the whole BCCH carrier (0 dB);
        CDMA pilot about 20 % (7 dB). 0 compares the total received power with the sensitivity.
    noise_dbm
        receiver noise in the bandwidth of that reference signal, dBm
        ([`thermal_noise_dbm`][bvlos.config.parameters.thermal_noise_dbm] with a 9 dB noise figure: 15 kHz -123.2, 30
        kHz -120.2, 200 kHz -112.0, 1.2288 MHz -104.1, 3.84 MHz
        -99.2); used by ``model = "3gpp"`` (SINR).
    sinr_threshold_db
        SINR of that reference signal below which the control link fails, dB: LTE/NR -6 (the Q_in
        threshold of radio-link monitoring), UMTS CPICH Ec/Io -15, CDMA pilot Ec/Io -15, GSM C/I 9; the threshold of
        ``model = "3gpp"``.
    """

    tx_power_dbm: float
    antenna_gain_dbi: float
    frequency_mhz: float
    antenna_height_m: float
    reference_offset_db: float = 0.0
    noise_dbm: float = -123.2
    sinr_threshold_db: float = -6.0

    def __post_init__(self) -> None:
        problems = []
        for name in ("tx_power_dbm", "antenna_gain_dbi", "reference_offset_db", "noise_dbm", "sinr_threshold_db"):
            if not math.isfinite(getattr(self, name)):
                problems.append(Problem(name, f"{name} = {getattr(self, name)} must be a finite number"))
        if not (self.frequency_mhz > 0 and math.isfinite(self.frequency_mhz)):
            problems.append(
                Problem("frequency_mhz", f"frequency_mhz = {self.frequency_mhz} must be a positive number of MHz")
            )
        if not (self.antenna_height_m >= 0 and math.isfinite(self.antenna_height_m)):
            problems.append(
                Problem(
                    "antenna_height_m", f"antenna_height_m = {self.antenna_height_m} must be a number of metres ≥ 0"
                )
            )
        raise_problems("radio profile: ", problems)


#: Default transmitters by OpenCelliD ``radio`` value: FIELD.md "Link model parameters" for LTE (46 dBm,
#: 15 dBi, sites 25-40 m), typical macro values for the others.
RADIO_PROFILES: dict[str, RadioProfile] = {
    "GSM": RadioProfile(43.0, 15.0, 900.0, 30.0, 0.0, round(thermal_noise_dbm(200e3), 1), 9.0),
    "UMTS": RadioProfile(43.0, 15.0, 2100.0, 30.0, 10.0, round(thermal_noise_dbm(3.84e6), 1), -15.0),
    "LTE": RadioProfile(46.0, 15.0, 1800.0, 30.0, 10.0 * math.log10(1200.0), round(thermal_noise_dbm(15e3), 1), -6.0),
    "NR": RadioProfile(
        46.0, 17.0, 3500.0, 25.0, 10.0 * math.log10(273.0 * 12.0), round(thermal_noise_dbm(30e3), 1), -6.0
    ),
    "CDMA": RadioProfile(43.0, 15.0, 850.0, 30.0, 7.0, round(thermal_noise_dbm(1.2288e6), 1), -15.0),
}

#: Order in which a tower merged from rows of several radio types picks the one the drone uses.
RADIO_PREFERENCE: tuple[str, ...] = ("LTE", "NR", "UMTS", "GSM", "CDMA")


HANDOVER_MODELS = ("constant", "link")


@dataclass(frozen=True)
class Handover:
    """Parameters of the handover model; see the module docstring.

    Attributes
    ----------
    model
        ``"constant"`` or ``"link"``.
    success
        P_HSR of the constant model (the paper's ½).
    p_max
        ceiling of the link model.
    hysteresis_db
        margin above the sensitivity at which the link model gives ``p_max/2``, dB.
    scale_db
        steepness of the link model, dB.
    """

    model: str = "constant"
    success: float = 0.5
    p_max: float = 0.99
    hysteresis_db: float = 3.0
    scale_db: float = 2.0

    def __post_init__(self) -> None:
        problems = []
        if self.model not in HANDOVER_MODELS:
            problems.append(
                Problem("model", f"model = {self.model!r} is not one of {', '.join(map(repr, HANDOVER_MODELS))}")
            )
        if not (0.0 <= self.success <= 1.0):
            problems.append(Problem("success", f"success = {self.success} must lie in [0, 1]"))
        if not (0.0 < self.p_max <= 1.0):
            problems.append(Problem("p_max", f"p_max = {self.p_max} must lie in (0, 1]"))
        if not math.isfinite(self.hysteresis_db):
            problems.append(
                Problem("hysteresis_db", f"hysteresis_db = {self.hysteresis_db} must be a finite number of dB")
            )
        if not (self.scale_db > 0 and math.isfinite(self.scale_db)):
            problems.append(Problem("scale_db", f"scale_db = {self.scale_db} must be a positive number of dB"))
        raise_problems("handover: ", problems)


@dataclass(frozen=True)
class DroneProfile:
    """The drone, for the ground-risk model.

    Defaults are the worked example of [model §8][model-examples]: a 4 kg multirotor at 12 m/s with an exposed
    (lethal) area of 0.8 m², 10⁻³ failures per flight hour, sheltering factor 0.5.
    """

    mass_kg: float = 4.0
    cruise_speed_mps: float = 12.0
    exposed_area_m2: float = 0.8
    failure_rate_per_hour: float = 1e-3
    sheltering: float = 0.5
    #: vertical speeds of take-off and landing, m/s, and the endurance in minutes (None: not checked)
    climb_speed_mps: float = 3.0
    descent_speed_mps: float = 2.0
    endurance_min: float | None = None


@dataclass(frozen=True)
class Objective:
    """Weights of the three factors in the edge weight ([model §5][model-graph]); the paper's default is all 1.

    ``distance_per_km`` and ``climb_per_100m`` add flight costs to each move's weight ([model §9][model-flight]):
    per km of 3D length between the two cube centres, per 100 m climbed. They change which route
    is optimal, never the reported probabilities.
    """

    ground_safeness: float = 1.0
    link_reliability: float = 1.0
    handover: float = 1.0
    distance_per_km: float = 0.0
    climb_per_100m: float = 0.0


#: Default radius of the disc a node obstacle becomes, metres.
NODE_BUFFER_M = 2.0
#: Default buffer on each side of a line obstacle (power line, aerialway), metres.
LINE_BUFFER_M = 5.0
#: Residential floor area per resident, m² (the dasymetric refinement and the OSM-only estimate).
M2_PER_RESIDENT = 40.0
#: A tower on a building stands this far above its roof, metres.
ROOFTOP_MAST_M = 3.0
