"""Standard fire behaviour fuel models and the Rothermel (1972) / Albini (1976) surface fire model.

Fuel models (the tables below are data, transcribed from the publications):
- Anderson's 13 (Anderson 1982, "Aids to determining fuel models for estimating fire behavior", USDA Forest
  Service GTR INT-122, table 1; loads in tons/acre, 1-h SAV in 1/ft, depth in ft, dead moisture of extinction in
  %), numbers 1-13, codes FM1-FM13; live SAV 1500 1/ft and heat content 8000 Btu/lb (Albini 1976);
- Scott & Burgan's 40 (Scott and Burgan 2005, "Standard fire behavior fuel models: a comprehensive set for use
  with Rothermel's surface fire spread model", USDA FS RMRS-GTR-153, tables 7-13), numbers 101-204, codes GR1-SB4;
  every model with a live herbaceous load is dynamic (its herbaceous load cures with its moisture);
- the non-burnable NB1, NB2, NB3, NB8, NB9 (91, 92, 93, 98, 99), plus 0 for this package's cleared ground.

The surface fire model is Rothermel's heterogeneous fuel bed as Albini (1976, "Estimating wildfire behavior and
effects", USDA FS GTR INT-30) wrote it for computers and Andrews (2018, "The Rothermel surface fire spread model
and associated developments", USDA FS RMRS-GTR-371) documents it for BehavePlus: per size-class surface-area
weights within the dead and live categories, per-class heat of preignition (the heat sink), the dead and live
reaction intensities with their own moisture damping, the live moisture of extinction (Albini 1976 p. 89, from
the fine dead to fine live load ratio), Scott & Burgan's dynamic herbaceous load transfer (live herbaceous
moisture 30 % or below: all cured; 120 % or above: none; linear between), the wind limit (effective wind capped at
0.9 I_R in ft/min with I_R in Btu/ft^2/min, Rothermel 1972 / Andrews 2012 RMRS-GTR-266 and 2018), the vector sum
of wind and slope, and the elliptical fire shape: Anderson's (1983, USDA FS RP INT-305) length-to-breadth ratio
of the effective wind (capped at 8), with the spread rate at angle theta from the head measured from the
ignition point R(theta) = R_head (1 - e) / (1 - e cos theta) (e the eccentricity). Every choice where the
publications leave room follows the Behave engine that BehavePlus runs, which `tests/test_wildfire_behave.py`
compares against over every model, four standard moisture scenarios, winds and slopes.

Everything is vectorised numpy: `bed_params` (per model and moisture, once), `ellipse` (per cell or per query).

Why one file of about 600 lines: about half of it is the fuel model tables (data transcribed from the publications);
the Rothermel model that reads them sits beside them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

TONS_PER_ACRE_TO_KG_M2 = 0.224170
TONS_PER_ACRE_TO_LB_FT2 = 2000.0 / 43560.0
FT_TO_M = 0.3048
FT_PER_MIN_TO_M_S = FT_TO_M / 60.0
MPH_TO_M_S = 0.44704
#: standard SAV of the 10-h and 100-h dead classes, 1/ft (Albini 1976; Anderson 1982)
SAV_10H = 109.0
SAV_100H = 30.0
#: Rothermel's fuel constants: particle density lb/ft^3, total and effective mineral (silica) content
PARTICLE_DENSITY_LB_FT3 = 32.0
MINERAL_TOTAL = 0.0555
MINERAL_EFFECTIVE = 0.010
#: default heat content, Btu/lb, and in SI (MJ/kg)
HEAT_CONTENT_BTU_LB = 8000.0
HEAT_CONTENT_MJ_KG = 18.61
BTU_FT2_MIN_TO_KW_M2 = 1055.06 / (0.092903 * 60.0) / 1000.0
#: Anderson (1983) length-to-breadth cap of a surface fire (Behave)
MAX_LENGTH_TO_BREADTH = 8.0


@dataclass(frozen=True)
class FuelModel:
    """One standard fuel model (loads in tons/acre, SAV in 1/ft, depth in ft, moisture of extinction a fraction)."""

    number: int
    """Standard number: 1-13 Anderson, 101-204 Scott & Burgan, 91-99 non-burnable, 0 this package's cleared ground."""
    code: str
    """Standard code: FM1-FM13, GR1 ... SB4, NB1 ... NB9 ('NB0' for 0)."""
    name: str
    load_1h: float
    load_10h: float
    load_100h: float
    load_lh: float
    """live herbaceous load"""
    load_lw: float
    """live woody load"""
    sav_1h: float
    sav_lh: float
    sav_lw: float
    depth_ft: float
    moisture_ext: float
    """dead fuel moisture of extinction, fraction"""
    heat_dead: float = HEAT_CONTENT_BTU_LB
    heat_live: float = HEAT_CONTENT_BTU_LB
    dynamic: bool = False
    """herbaceous load transfers to dead with curing (Scott & Burgan 2005)"""
    symbol: str = ""
    """one-character symbol in terrain files' fuel sections ('' where the model has none: use its code)"""

    @property
    def burnable(self) -> bool:
        return self.load_1h + self.load_10h + self.load_100h + self.load_lh + self.load_lw > 0

    @property
    def load_kg_m2(self) -> float:
        """Total load (dead and live), kg/m^2."""
        return (self.load_1h + self.load_10h + self.load_100h + self.load_lh + self.load_lw) * TONS_PER_ACRE_TO_KG_M2


# fmt: off
#: The published tables. Columns: number, code, 1-h, 10-h, 100-h, live herb, live woody (tons/acre), SAV 1-h,
#: live herb, live woody (1/ft), depth (ft), dead Mx (%), heat content dead / live (Btu/lb), dynamic, symbol, name.
#: Anderson (1982) table 1 (live SAV 1500, Albini 1976); Scott & Burgan (2005) tables 7-13 (GR6: 9000 Btu/lb).
_TABLE = """
1   FM1  0.74  0.00  0.00 0.00 0.00 3500 1500 1500 1.0 12 8000 8000 n g short grass (1 ft)
2   FM2  2.00  1.00  0.50 0.50 0.00 3000 1500 1500 1.0 15 8000 8000 n - timber (grass and understory)
3   FM3  3.01  0.00  0.00 0.00 0.00 1500 1500 1500 2.5 25 8000 8000 n G tall grass (2.5 ft)
4   FM4  5.01  4.01  2.00 0.00 5.01 2000 1500 1500 6.0 20 8000 8000 n - chaparral (6 ft)
5   FM5  1.00  0.50  0.00 0.00 2.00 2000 1500 1500 2.0 20 8000 8000 n - brush (2 ft)
6   FM6  1.50  2.50  2.00 0.00 0.00 1750 1500 1500 2.5 25 8000 8000 n b dormant brush, hardwood slash
7   FM7  1.13  1.87  1.50 0.00 0.37 1750 1500 1500 2.5 40 8000 8000 n - southern rough
8   FM8  1.50  1.00  2.50 0.00 0.00 2000 1500 1500 0.2 30 8000 8000 n t closed timber litter
9   FM9  2.92  0.41  0.15 0.00 0.00 2500 1500 1500 0.2 25 8000 8000 n h hardwood litter
10  FM10 3.01  2.00  5.01 0.00 2.00 2000 1500 1500 1.0 25 8000 8000 n - timber (litter and understory)
11  FM11 1.50  4.51  5.51 0.00 0.00 1500 1500 1500 1.0 15 8000 8000 n - light logging slash
12  FM12 4.01 14.03 16.53 0.00 0.00 1500 1500 1500 2.3 20 8000 8000 n - medium logging slash
13  FM13 7.01 23.04 28.05 0.00 0.00 1500 1500 1500 3.0 25 8000 8000 n - heavy logging slash
101 GR1  0.10  0.00  0.00 0.30 0.00 2200 2000 1500 0.4 15 8000 8000 y - short, sparse dry climate grass
102 GR2  0.10  0.00  0.00 1.00 0.00 2000 1800 1500 1.0 15 8000 8000 y - low load, dry climate grass
103 GR3  0.10  0.40  0.00 1.50 0.00 1500 1300 1500 2.0 30 8000 8000 y - low load, very coarse, humid climate grass
104 GR4  0.25  0.00  0.00 1.90 0.00 2000 1800 1500 2.0 15 8000 8000 y - moderate load, dry climate grass
105 GR5  0.40  0.00  0.00 2.50 0.00 1800 1600 1500 1.5 40 8000 8000 y - low load, humid climate grass
106 GR6  0.10  0.00  0.00 3.40 0.00 2200 2000 1500 1.5 40 9000 9000 y - moderate load, humid climate grass
107 GR7  1.00  0.00  0.00 5.40 0.00 2000 1800 1500 3.0 15 8000 8000 y - high load, dry climate grass
108 GR8  0.50  1.00  0.00 7.30 0.00 1500 1300 1500 4.0 30 8000 8000 y - high load, very coarse, humid climate grass
109 GR9  1.00  1.00  0.00 9.00 0.00 1800 1600 1500 5.0 40 8000 8000 y - very high load, humid climate grass
121 GS1  0.20  0.00  0.00 0.50 0.65 2000 1800 1800 0.9 15 8000 8000 y - low load, dry climate grass-shrub
122 GS2  0.50  0.50  0.00 0.60 1.00 2000 1800 1800 1.5 15 8000 8000 y - moderate load, dry climate grass-shrub
123 GS3  0.30  0.25  0.00 1.45 1.25 1800 1600 1600 1.8 40 8000 8000 y - moderate load, humid climate grass-shrub
124 GS4  1.90  0.30  0.10 3.40 7.10 1800 1600 1600 2.1 40 8000 8000 y - high load, humid climate grass-shrub
141 SH1  0.25  0.25  0.00 0.15 1.30 2000 1800 1600 1.0 15 8000 8000 y - low load dry climate shrub
142 SH2  1.35  2.40  0.75 0.00 3.85 2000 1800 1600 1.0 15 8000 8000 n - moderate load dry climate shrub
143 SH3  0.45  3.00  0.00 0.00 6.20 1600 1800 1400 2.4 40 8000 8000 n - moderate load, humid climate shrub
144 SH4  0.85  1.15  0.20 0.00 2.55 2000 1800 1600 3.0 30 8000 8000 n - low load, humid climate timber-shrub
145 SH5  3.60  2.10  0.00 0.00 2.90  750 1800 1600 6.0 15 8000 8000 n - high load, dry climate shrub
146 SH6  2.90  1.45  0.00 0.00 1.40  750 1800 1600 2.0 30 8000 8000 n - low load, humid climate shrub
147 SH7  3.50  5.30  2.20 0.00 3.40  750 1800 1600 6.0 15 8000 8000 n - very high load, dry climate shrub
148 SH8  2.05  3.40  0.85 0.00 4.35  750 1800 1600 3.0 40 8000 8000 n - high load, humid climate shrub
149 SH9  4.50  2.45  0.00 1.55 7.00  750 1800 1500 4.4 40 8000 8000 y - very high load, humid climate shrub
161 TU1  0.20  0.90  1.50 0.20 0.90 2000 1800 1600 0.6 20 8000 8000 y - low load dry climate timber-grass-shrub
162 TU2  0.95  1.80  1.25 0.00 0.20 2000 1800 1600 1.0 30 8000 8000 n - moderate load, humid climate timber-shrub
163 TU3  1.10  0.15  0.25 0.65 1.10 1800 1600 1400 1.3 30 8000 8000 y - moderate load, humid climate timber-grass-shrub
164 TU4  4.50  0.00  0.00 0.00 2.00 2300 1800 2000 0.5 12 8000 8000 n - dwarf conifer with understory
165 TU5  4.00  4.00  3.00 0.00 3.00 1500 1800  750 1.0 25 8000 8000 n - very high load, dry climate timber-shrub
181 TL1  1.00  2.20  3.60 0.00 0.00 2000 1800 1600 0.2 30 8000 8000 n - low load compact conifer litter
182 TL2  1.40  2.30  2.20 0.00 0.00 2000 1800 1600 0.2 25 8000 8000 n - low load broadleaf litter
183 TL3  0.50  2.20  2.80 0.00 0.00 2000 1800 1600 0.3 20 8000 8000 n - moderate load conifer litter
184 TL4  0.50  1.50  4.20 0.00 0.00 2000 1800 1600 0.4 25 8000 8000 n - small downed logs
185 TL5  1.15  2.50  4.40 0.00 0.00 2000 1800 1600 0.6 25 8000 8000 n - high load conifer litter
186 TL6  2.40  1.20  1.20 0.00 0.00 2000 1800 1600 0.3 25 8000 8000 n - moderate load broadleaf litter
187 TL7  0.30  1.40  8.10 0.00 0.00 2000 1800 1600 0.4 25 8000 8000 n - large downed logs
188 TL8  5.80  1.40  1.10 0.00 0.00 1800 1800 1600 0.3 35 8000 8000 n - long-needle litter
189 TL9  6.65  3.30  4.15 0.00 0.00 1800 1800 1600 0.6 35 8000 8000 n - very high load broadleaf litter
201 SB1  1.50  3.00 11.00 0.00 0.00 2000 1800 1600 1.0 25 8000 8000 n - low load activity fuel
202 SB2  4.50  4.25  4.00 0.00 0.00 2000 1800 1600 1.0 25 8000 8000 n - moderate load activity fuel or low load blowdown
203 SB3  5.50  2.75  3.00 0.00 0.00 2000 1800 1600 1.2 25 8000 8000 n - high load activity fuel or moderate blowdown
204 SB4  5.25  3.50  5.25 0.00 0.00 2000 1800 1600 2.7 25 8000 8000 n - high load blowdown
"""
# fmt: on
#: non-burnable: this package's cleared ground (0, the terrain's roads, water, rock, breaks, safety zones) and
#: Scott & Burgan's NB models
_NON_BURNABLE = (
    (0, "NB0", "-", "non-burnable (road, water, rock, bare ground, cleared safety zone)"),
    (91, "NB1", "", "urban / developed"),
    (92, "NB2", "", "snow / ice"),
    (93, "NB3", "", "agricultural"),
    (98, "NB8", "", "open water"),
    (99, "NB9", "", "bare ground"),
)


def _parse_table() -> dict[int, FuelModel]:
    out: dict[int, FuelModel] = {}
    for n, code, sym, name in _NON_BURNABLE:
        out[n] = FuelModel(n, code, name, 0, 0, 0, 0, 0, 1500, 1500, 1500, 1.0, 0.1, symbol=sym)
    for line in _TABLE.strip().splitlines():
        f = line.split(maxsplit=16)
        out[int(f[0])] = FuelModel(
            number=int(f[0]),
            code=f[1],
            name=f[16],
            load_1h=float(f[2]),
            load_10h=float(f[3]),
            load_100h=float(f[4]),
            load_lh=float(f[5]),
            load_lw=float(f[6]),
            sav_1h=float(f[7]),
            sav_lh=float(f[8]),
            sav_lw=float(f[9]),
            depth_ft=float(f[10]),
            moisture_ext=float(f[11]) / 100.0,
            heat_dead=float(f[12]),
            heat_live=float(f[13]),
            dynamic=f[14] == "y",
            symbol="" if f[15] == "-" else f[15],
        )
    return out


#: every shipped model by its standard number
FUEL_MODELS: dict[int, FuelModel] = _parse_table()
FUEL_CODES: dict[str, int] = {m.code.upper(): n for n, m in FUEL_MODELS.items()}
#: one-character terrain-file symbols (`-` non-burnable, `g` FM1, `G` FM3, `b` FM6, `t` FM8, `h` FM9)
FUEL_SYMBOLS: dict[str, int] = {m.symbol: n for n, m in FUEL_MODELS.items() if m.symbol}
#: the burnable standard models (53: Anderson's 13 and Scott & Burgan's 40)
BURNABLE_MODELS: tuple[int, ...] = tuple(n for n, m in FUEL_MODELS.items() if m.burnable)
NON_BURNABLE = 0
SHORT_GRASS, TALL_GRASS, BRUSH, TIMBER_LITTER, HARDWOOD_LITTER = 1, 3, 6, 8, 9
#: size of the per-model lookup tables (model numbers fit a uint8)
LUT_SIZE = 256
#: bool [256]: a standard number in the table
KNOWN = np.zeros(LUT_SIZE, bool)
KNOWN[list(FUEL_MODELS)] = True
#: bool [256]: burnable
BURNABLE = np.zeros(LUT_SIZE, bool)
BURNABLE[list(BURNABLE_MODELS)] = True


def model_number(model: int | str | np.integer) -> int:
    """A shipped model's standard number from its number or code ('GR2', 'fm1', '102', 102); ValueError if unknown."""
    if isinstance(model, bool):
        raise TypeError(f"fuel model must be a number or a code string, got {model!r}")
    if isinstance(model, int | np.integer):
        n = int(model)
    elif isinstance(model, str):
        s = model.strip().upper()
        if s in FUEL_CODES:
            return FUEL_CODES[s]
        try:
            n = int(s)
        except ValueError:
            raise ValueError(
                f"unknown fuel model code {model!r} (codes FM1-FM13, GR1-GR9, GS1-GS4, SH1-SH9, TU1-TU5, TL1-TL9, "
                "SB1-SB4, NB1-NB9, or a standard number)"
            ) from None
    else:
        raise TypeError(f"fuel model must be a number or a code string, got {type(model).__name__}")
    if n not in FUEL_MODELS:
        raise ValueError(
            f"unknown fuel model number {n} (shipped: 0, 1-13, 91-93, 98, 99, 101-109, 121-124, 141-149, 161-165, "
            "181-189, 201-204)"
        )
    return n


class Moisture(NamedTuple):
    """Fuel moisture by size class, fractions of dry weight."""

    d1: float
    d10: float
    d100: float
    lh: float
    lw: float


#: live moistures a single dead-moisture number gets: Scott & Burgan's (2005) "low" live scenario L2 (live
#: herbaceous 60 %, two-thirds cured; live woody 90 %), matching the default 6 % dead (their D2: 6 / 7 / 8 %)
DEFAULT_LIVE_HERB = 0.60
DEFAULT_LIVE_WOODY = 0.90
#: Scott & Burgan's (2005, table 6) moisture scenarios: dead D1-D4 (very low, low, moderate, high) with the live
#: L1-L4 of the same name
MOISTURE_SCENARIOS: dict[str, Moisture] = {
    "D1L1": Moisture(0.03, 0.04, 0.05, 0.30, 0.60),
    "D2L2": Moisture(0.06, 0.07, 0.08, 0.60, 0.90),
    "D3L3": Moisture(0.09, 0.10, 0.11, 0.90, 1.20),
    "D4L4": Moisture(0.12, 0.13, 0.14, 1.20, 1.50),
}


def as_moisture(moisture: float | Mapping[str, float] | Moisture, where: str = "moisture") -> Moisture:
    """A `Moisture` from a mapping with keys d1, d10, d100, lh, lw (fractions), a Moisture, or one number (every
    dead class; live at DEFAULT_LIVE_HERB / DEFAULT_LIVE_WOODY). Clear errors name what is wrong."""
    if isinstance(moisture, Moisture):
        vals = moisture._asdict()
    elif isinstance(moisture, Mapping):
        keys = set(moisture)
        want = set(Moisture._fields)
        if keys != want:
            missing, extra = sorted(want - keys), sorted(keys - want)
            raise ValueError(
                f"{where} must map exactly d1, d10, d100, lh, lw (fractions)"
                + (f"; missing {', '.join(missing)}" if missing else "")
                + (f"; unknown {', '.join(map(str, extra))}" if extra else "")
            )
        vals = dict(moisture)
    elif isinstance(moisture, int | float | np.floating | np.integer) and not isinstance(moisture, bool):
        d = float(moisture)
        vals = {"d1": d, "d10": d, "d100": d, "lh": DEFAULT_LIVE_HERB, "lw": DEFAULT_LIVE_WOODY}
    else:
        raise TypeError(f"{where} must be a number (every dead class) or a mapping d1, d10, d100, lh, lw")
    out = {}
    for k in Moisture._fields:
        v = vals[k]
        try:
            v = float(v)
        except (TypeError, ValueError):
            raise TypeError(f"{where}[{k!r}] must be a number, got {v!r}") from None
        hi = 1.0 if k.startswith("d") else 5.0
        if not (0.0 < v < hi) or not math.isfinite(v):
            kind = "dead" if k.startswith("d") else "live"
            raise ValueError(f"{where}[{k!r}] = {v!r}: {kind} fuel moisture must be a fraction in (0, {hi:g})")
        out[k] = v
    return Moisture(**out)


class BedParams(NamedTuple):
    """Per model (arrays over the models asked for): the fuel bed's no-wind, no-slope fire and its wind and slope
    coefficients, in Rothermel's English units where noted."""

    r0_ft_min: np.ndarray
    """no-wind, no-slope rate of spread, ft/min"""
    reaction_btu: np.ndarray
    """reaction intensity I_R, Btu/ft^2/min"""
    sigma: np.ndarray
    """characteristic SAV, 1/ft"""
    wind_c: np.ndarray
    wind_b: np.ndarray
    wind_e: np.ndarray
    ratio: np.ndarray
    """relative packing ratio beta / beta_op"""
    slope_k: np.ndarray
    """phi_s = slope_k tan^2(slope)"""

    @property
    def residence_s(self) -> np.ndarray:
        """Flame residence time, s (Anderson 1969: 384 / sigma minutes)."""
        with np.errstate(divide="ignore"):
            return np.where(self.sigma > 0, 384.0 / np.where(self.sigma > 0, self.sigma, 1.0) * 60.0, 0.0)

    @property
    def reaction_kw_m2(self) -> np.ndarray:
        return self.reaction_btu * BTU_FT2_MIN_TO_KW_M2

    @property
    def r0_m_s(self) -> np.ndarray:
        return self.r0_ft_min * FT_PER_MIN_TO_M_S


def _size_bin(sav: np.ndarray) -> np.ndarray:
    """Albini's (1976) SAV size bins for the net-load weights: >= 1200, 192, 96, 48, 16 1/ft (5: none)."""
    return np.select([sav >= 1200, sav >= 192, sav >= 96, sav >= 48, sav >= 16], [0, 1, 2, 3, 4], 5)


def _bed_one(fm: FuelModel, m: Moisture) -> tuple[float, ...]:
    """Rothermel's heterogeneous bed for one model: (R0 ft/min, I_R, sigma, C, B, E, beta/beta_op, slope_k)."""
    if not fm.burnable:
        return (0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0)
    k = TONS_PER_ACRE_TO_LB_FT2
    # dead: 1-h, 10-h, 100-h, cured herbaceous (at the 1-h moisture); live: herbaceous, woody
    w_d = np.array([fm.load_1h, fm.load_10h, fm.load_100h, 0.0]) * k
    w_l = np.array([fm.load_lh, fm.load_lw]) * k
    s_d = np.array([fm.sav_1h, SAV_10H, SAV_100H, fm.sav_lh])
    s_l = np.array([fm.sav_lh, fm.sav_lw])
    m_d = np.array([m.d1, m.d10, m.d100, m.d1])
    m_l = np.array([m.lh, m.lw])
    has_live = w_l.sum() > 0  # counted before the transfer (Behave)
    if fm.dynamic and w_l[0] > 0:
        # Scott & Burgan (2005): cured fraction 1 at <= 30 % live herbaceous moisture, 0 at >= 120 %, linear between
        # (Behave's 1.333 - 1.11 m)
        cured = 1.0 if m.lh < 0.30 else (max(1.333 - 1.11 * m.lh, 0.0) if m.lh <= 1.20 else 0.0)
        w_d[3] = w_l[0] * cured
        w_l[0] -= w_d[3]
    h_d = np.full(4, fm.heat_dead)
    h_l = np.full(2, fm.heat_live)
    # surface-area weights (Rothermel 1972 eqs. 53-57; Albini 1976)
    a_d = w_d * s_d / PARTICLE_DENSITY_LB_FT3
    a_l = w_l * s_l / PARTICLE_DENSITY_LB_FT3
    A_d, A_l = a_d.sum(), a_l.sum()
    f_d = a_d / A_d if A_d > 1e-7 else np.zeros(4)
    f_l = a_l / A_l if A_l > 1e-7 else np.zeros(2)
    F_d = A_d / (A_d + A_l)
    F_l = 1.0 - F_d

    # size-sorted weights for the net load (Albini 1976 p. 88): the summed area fraction of the class's SAV bin
    def g_of(f: np.ndarray, s: np.ndarray) -> np.ndarray:
        b = _size_bin(s)
        sums = np.bincount(b, weights=f, minlength=6)
        sums[5] = 0.0
        return sums[b]

    g_d, g_l = g_of(f_d, s_d), g_of(f_l, s_l)
    # live moisture of extinction (Albini 1976 p. 89)
    mx_d = fm.moisture_ext
    mx_l = 0.0
    if has_live:
        fine_d_w = w_d * np.exp(-138.0 / s_d)
        fine_d = fine_d_w.sum()
        mf_d = (fine_d_w * m_d).sum() / fine_d if fine_d > 1e-7 else 0.0
        fine_l = (w_l * np.exp(-500.0 / s_l)).sum()
        ratio_dl = fine_d / fine_l if fine_l > 1e-7 else 0.0
        mx_l = max(2.9 * ratio_dl * (1.0 - mf_d / mx_d) - 0.226, mx_d)
    # category weighted values
    wn_d = (g_d * w_d * (1.0 - MINERAL_TOTAL)).sum()
    wn_l = (g_l * w_l * (1.0 - MINERAL_TOTAL)).sum()
    heat_d, heat_l = (f_d * h_d).sum(), (f_l * h_l).sum()
    mo_d, mo_l = (f_d * m_d).sum(), (f_l * m_l).sum()
    se_d, se_l = f_d.sum() * MINERAL_EFFECTIVE, f_l.sum() * MINERAL_EFFECTIVE
    sigma = F_d * (f_d * s_d).sum() + F_l * (f_l * s_l).sum()
    depth = fm.depth_ft
    rho_b = (w_d.sum() + w_l.sum()) / depth
    beta = rho_b / PARTICLE_DENSITY_LB_FT3
    beta_op = 3.348 * sigma**-0.8189
    ratio = beta / beta_op
    # heat sink: per class heat of preignition, effective heating number exp(-138 / sigma_ij) (Rothermel eq. 77)
    qig_d = 250.0 + 1116.0 * m_d
    qig_l = 250.0 + 1116.0 * m_l
    heat_sink = rho_b * (
        F_d * (f_d * np.exp(-138.0 / s_d) * qig_d).sum() + F_l * (f_l * np.exp(-138.0 / s_l) * qig_l).sum()
    )
    xi = math.exp((0.792 + 0.681 * math.sqrt(sigma)) * (beta + 0.1)) / (192.0 + 0.2595 * sigma)
    a = 133.0 * sigma**-0.7913
    gmax = sigma**1.5 / (495.0 + 0.0594 * sigma**1.5)
    gamma = gmax * ratio**a * math.exp(a * (1.0 - ratio))

    def eta_m(mo: float, mx: float) -> float:
        if mx <= 0.0 or mo >= mx:
            return 0.0
        r = mo / mx
        return 1.0 - 2.59 * r + 5.11 * r * r - 3.52 * r**3

    def eta_s(se: float) -> float:
        return min(0.174 * se**-0.19, 1.0) if se > 0 else 0.0

    ir = gamma * (wn_d * heat_d * eta_m(mo_d, mx_d) * eta_s(se_d) + wn_l * heat_l * eta_m(mo_l, mx_l) * eta_s(se_l))
    r0 = ir * xi / heat_sink if heat_sink > 1e-7 else 0.0
    c = 7.47 * math.exp(-0.133 * sigma**0.55)
    b = 0.02526 * sigma**0.54
    e = 0.715 * math.exp(-3.59e-4 * sigma)
    return (r0, ir, sigma, c, b, e, ratio, 5.275 * beta**-0.3)


_BED_CACHE: dict[Moisture, tuple[np.ndarray, ...]] = {}


def bed_lut(moisture: Moisture) -> BedParams:
    """BedParams of every shipped model at `moisture`, as lookup tables [256] indexed by model number."""
    hit = _BED_CACHE.get(moisture)
    if hit is None:
        cols = np.zeros((8, LUT_SIZE))
        cols[4] = 1.0  # B (unused where not burnable)
        cols[6] = 1.0
        for n, fm in FUEL_MODELS.items():
            cols[:, n] = _bed_one(fm, moisture)
        hit = tuple(cols)
        if len(_BED_CACHE) > 64:
            _BED_CACHE.clear()
        _BED_CACHE[moisture] = hit
    return BedParams(*hit)


class Ellipse(NamedTuple):
    """The fire of a cell or a query (arrays, broadcast): head rate, eccentricity and direction of max spread."""

    head_m_s: np.ndarray
    eccentricity: np.ndarray
    length_to_breadth: np.ndarray
    dir_row: np.ndarray
    """unit vector (row, col) of the direction of maximum spread (0, 0 with no wind and no slope)"""
    dir_col: np.ndarray
    effective_wind_m_s: np.ndarray
    wind_limited: np.ndarray

    def rate(self, cos_theta: np.ndarray) -> np.ndarray:
        """Rate of spread (m/s) at an angle theta from the direction of max spread, from the ignition point
        (Behave's FromIgnitionPoint: R (1 - e) / (1 - e cos theta))."""
        e = self.eccentricity
        return self.head_m_s * (1.0 - e) / (1.0 - e * cos_theta)


def ellipse(
    bed: BedParams,
    model: np.ndarray,
    wind_m_s: np.ndarray | float,
    wind_row: np.ndarray | float,
    wind_col: np.ndarray | float,
    tan_slope: np.ndarray | float,
    up_row: np.ndarray | float,
    up_col: np.ndarray | float,
) -> Ellipse:
    """Behave's surface fire at each element: midflame wind `wind_m_s` blowing towards unit vector (wind_row,
    wind_col), slope tan(slope) rising towards unit vector (up_row, up_col). `model` indexes the `bed_lut` tables."""
    model = np.asarray(model, dtype=np.int64)
    r0 = bed.r0_ft_min[model]
    ir = bed.reaction_btu[model]
    c, b, e_, ratio = bed.wind_c[model], bed.wind_b[model], bed.wind_e[model], bed.ratio[model]
    u = np.maximum(np.asarray(wind_m_s, dtype=np.float64), 0.0) / FT_PER_MIN_TO_M_S
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        phi_w = np.where(u > 1e-7, c * u**b * ratio**-e_, 0.0)
        limit = 0.9 * ir  # ft/min (Rothermel 1972; Behave)
        phi_s = np.minimum(bed.slope_k[model] * np.asarray(tan_slope, dtype=np.float64) ** 2, limit)
        # vector sum of the slope and wind rates (Rothermel 1972 / Albini; Behave)
        x_r = r0 * (phi_s * up_row + phi_w * wind_row)
        x_c = r0 * (phi_s * up_col + phi_w * wind_col)
        mag = np.hypot(x_r, x_c)
        head = r0 + mag
        ok = r0 > 0
        phi_e = np.where(ok, head / np.where(ok, r0, 1.0) - 1.0, 0.0)
        u_eff = np.where(ok & (phi_e > 0), (phi_e * ratio**e_ / c) ** (1.0 / b), 0.0)
        limited = ok & (u_eff > limit)
        head = np.where(limited, r0 * (1.0 + c * limit**b * ratio**-e_), head)
        u_eff = np.where(limited, limit, u_eff)
        mph = u_eff * FT_PER_MIN_TO_M_S / MPH_TO_M_S
        lb = np.where(
            mph > 1e-7,
            np.minimum(0.936 * np.exp(0.1147 * mph) + 0.461 * np.exp(-0.0692 * mph) - 0.397, MAX_LENGTH_TO_BREADTH),
            1.0,
        )
        ecc = np.where(lb > 1.0, np.sqrt(np.maximum(lb * lb - 1.0, 0.0)) / lb, 0.0)
        d_r = np.where(mag > 0, x_r / np.where(mag > 0, mag, 1.0), 0.0)
        d_c = np.where(mag > 0, x_c / np.where(mag > 0, mag, 1.0), 0.0)
    return Ellipse(head * FT_PER_MIN_TO_M_S, ecc, lb, d_r, d_c, u_eff * FT_PER_MIN_TO_M_S, limited)


@dataclass(frozen=True)
class SpreadRates:
    """Head, flank (90 degrees from the head) and back (180 degrees) rates of spread from the ignition point, m/s,
    with the ellipse behind them. Also readable as a mapping: rates["head"]."""

    head: np.ndarray | float
    flank: np.ndarray | float
    back: np.ndarray | float
    length_to_breadth: np.ndarray | float
    effective_wind_m_s: np.ndarray | float
    wind_limited: np.ndarray | bool

    def __getitem__(self, key: str):
        if key not in ("head", "flank", "back", "length_to_breadth", "effective_wind_m_s", "wind_limited"):
            raise KeyError(key)
        return getattr(self, key)


def spread_rates(
    model: int | str,
    moisture: float | Mapping[str, float] | Moisture,
    wind_m_s: float | np.ndarray,
    slope_pct: float | np.ndarray,
) -> SpreadRates:
    """Behave's surface fire for one fuel model: the midflame wind (m/s) blows straight upslope on a slope of
    `slope_pct` percent (rise over run x 100). `model` is a standard number (1, 102) or code ('FM1', 'GR2'),
    `moisture` a mapping d1, d10, d100, lh, lw of fractions (or one number: every dead class, default live).
    Winds and slopes broadcast (numpy arrays in, arrays out; floats in, floats out)."""
    n = model_number(model)
    m = as_moisture(moisture)
    w = np.asarray(wind_m_s, dtype=np.float64)
    s = np.asarray(slope_pct, dtype=np.float64)
    if not np.all(np.isfinite(w)) or np.any(w < 0):
        raise ValueError(f"wind_m_s must be finite and >= 0, got {wind_m_s!r}")
    if not np.all(np.isfinite(s)) or np.any(s < 0):
        raise ValueError(f"slope_pct must be finite and >= 0 (the wind blows upslope), got {slope_pct!r}")
    w, s = np.broadcast_arrays(w, s)
    el = ellipse(bed_lut(m), np.full(w.shape, n), w, 1.0, 0.0, s / 100.0, 1.0, 0.0)
    head = el.head_m_s
    flank = el.rate(np.zeros_like(head))
    back = el.rate(-np.ones_like(head))
    scalar = np.ndim(wind_m_s) == 0 and np.ndim(slope_pct) == 0

    def out(a):
        return a.item() if scalar else a

    return SpreadRates(
        out(head), out(flank), out(back), out(el.length_to_breadth), out(el.effective_wind_m_s), out(el.wind_limited)
    )


def fuel_map_numbers(fuel_map: object, shape: tuple[int, int], where: str = "fuel_map") -> np.ndarray:
    """uint8 [H, W] standard model numbers from a fuel map: one model (number or code) for every cell, or an [H, W]
    array of numbers or code strings. Errors name the first bad cell."""
    if isinstance(fuel_map, int | str | np.integer) and not isinstance(fuel_map, bool):
        return np.full(shape, model_number(fuel_map), np.uint8)
    arr = np.asarray(fuel_map)
    if arr.shape != tuple(shape):
        raise ValueError(f"{where} must be one model or an array of shape {tuple(shape)}, got shape {arr.shape}")
    out = np.empty(shape, np.uint8)
    if arr.dtype.kind in "US" or arr.dtype == object:
        for v in np.unique(arr.astype(str)):
            try:
                out[arr.astype(str) == v] = model_number(str(v))
            except ValueError as e:
                r, c = np.argwhere(arr.astype(str) == v)[0]
                raise ValueError(f"{where} at row {r}, column {c}: {e}") from None
        return out
    if arr.dtype.kind not in "iuf":
        raise TypeError(f"{where} must hold model numbers or code strings, got dtype {arr.dtype}")
    for v in np.unique(arr):
        if not float(v).is_integer() or int(v) not in FUEL_MODELS:
            r, c = np.argwhere(arr == v)[0]
            raise ValueError(
                f"{where} at row {r}, column {c}: {v.item()!r} is not a standard fuel model number (1-13 Anderson, "
                "101-204 Scott & Burgan, 0 / 91-99 non-burnable)"
            )
        out[arr == v] = int(v)
    return out
