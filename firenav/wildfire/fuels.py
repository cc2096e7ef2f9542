"""Fuel models of the wildland scenario and their Rothermel (1972) spread parameters.

A documented subset of Anderson's 13 fire behaviour fuel models (Anderson 1982, USDA Forest Service GTR
INT-122, table 1: loads in tons/acre, 1-h surface-area-to-volume ratio in 1/ft, bed depth in ft, dead fuel
moisture of extinction in %), chosen because they carry no live fuel (so a single dead-fuel moisture is
enough), plus non-burnable ground. The no-wind, no-slope rate of spread R0 and the wind and slope factors
phi_w, phi_s come from Rothermel's homogeneous-bed equations (Rothermel 1972, USDA FS RP INT-115, in his
English units, converted once here), with the 10-h and 100-h classes at their standard 109 and 30 1/ft
(Anderson 1982) and the characteristic SAV and net load weighted by surface area (Rothermel 1972, eqs. 71-72).
Flame residence time is Anderson's tau = 384 / sigma minutes (Anderson 1969, USDA FS RP INT-69).

Everything here runs once per terrain in numpy; the spread kernel reads the resulting per-cell arrays.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

TONS_PER_ACRE_TO_KG_M2 = 0.224170
TONS_PER_ACRE_TO_LB_FT2 = 0.0459137
FT_TO_M = 0.3048
FT_PER_MIN_TO_M_S = FT_TO_M / 60.0
#: standard SAV of the 10-h and 100-h dead classes, 1/ft (Anderson 1982)
SAV_10H = 109.0
SAV_100H = 30.0
#: Rothermel's fuel constants: particle density lb/ft^3, heat content Btu/lb, total and effective mineral content
PARTICLE_DENSITY_LB_FT3 = 32.0
HEAT_CONTENT_BTU_LB = 8000.0
MINERAL_TOTAL = 0.0555
MINERAL_EFFECTIVE = 0.010
#: heat content in SI, MJ/kg (8000 Btu/lb)
HEAT_CONTENT_MJ_KG = 18.61


@dataclass(frozen=True)
class FuelModel:
    """One fuel model: Anderson (1982) loads and bed properties (tons/acre, 1/ft, ft, %)."""

    code: int
    """Anderson model number (0: non-burnable)."""
    symbol: str
    """One-character symbol in terrain files."""
    name: str
    """Anderson's name."""
    load_1h: float
    """1-h dead load, tons/acre."""
    load_10h: float
    """10-h dead load, tons/acre."""
    load_100h: float
    """100-h dead load, tons/acre."""
    sav_1h: float
    """Surface-area-to-volume ratio of the 1-h class, 1/ft."""
    depth_ft: float
    """Fuel bed depth, ft."""
    moisture_ext: float
    """Dead fuel moisture of extinction, fraction."""

    @property
    def burnable(self) -> bool:
        return self.code != 0

    @property
    def load_kg_m2(self) -> float:
        """Total dead load, kg/m^2."""
        return (self.load_1h + self.load_10h + self.load_100h) * TONS_PER_ACRE_TO_KG_M2


#: Fuel models by index (the per-cell fuel array stores the index). Anderson (1982) table 1 values.
FUEL_MODELS: tuple[FuelModel, ...] = (
    FuelModel(0, "-", "non-burnable (road, water, rock, bare ground, cleared safety zone)", 0, 0, 0, 1, 1, 1),
    FuelModel(1, "g", "short grass (1 ft)", 0.74, 0.0, 0.0, 3500.0, 1.0, 0.12),
    FuelModel(3, "G", "tall grass (2.5 ft)", 3.01, 0.0, 0.0, 1500.0, 2.5, 0.25),
    FuelModel(6, "b", "dormant brush, hardwood slash", 1.50, 2.50, 2.00, 1750.0, 2.5, 0.25),
    FuelModel(8, "t", "closed timber litter", 1.50, 1.00, 2.50, 2000.0, 0.2, 0.30),
    FuelModel(9, "h", "hardwood litter", 2.92, 0.41, 0.15, 2500.0, 0.2, 0.25),
)
NON_BURNABLE = 0
SHORT_GRASS, TALL_GRASS, BRUSH, TIMBER_LITTER, HARDWOOD_LITTER = 1, 2, 3, 4, 5
FUEL_SYMBOLS: dict[str, int] = {m.symbol: i for i, m in enumerate(FUEL_MODELS)}


@dataclass(frozen=True)
class RothermelParams:
    """Per fuel model: what the spread kernel needs, in SI units."""

    r0_m_s: np.ndarray
    """float64 [M]: no-wind, no-slope rate of spread, m/s (0 for non-burnable)."""
    wind_c: np.ndarray
    """float64 [M]: phi_w = wind_c * U^wind_b with U the midflame wind in ft/min (Rothermel eq. 47)."""
    wind_b: np.ndarray
    """float64 [M]: the exponent B of phi_w."""
    slope_k: np.ndarray
    """float64 [M]: phi_s = slope_k * tan(slope)^2 (Rothermel eq. 51)."""
    residence_s: np.ndarray
    """float64 [M]: flame residence time, s (Anderson 1969: 384 / sigma minutes)."""
    reaction_kw_m2: np.ndarray
    """float64 [M]: reaction intensity I_R, kW/m^2."""


def rothermel(moisture: float, models: tuple[FuelModel, ...] = FUEL_MODELS) -> RothermelParams:
    """Rothermel (1972) spread parameters of every model at dead fuel moisture `moisture` (fraction)."""
    if not 0.0 < moisture < 1.0:
        raise ValueError(f"dead fuel moisture must be a fraction in (0, 1), got {moisture!r}")
    m = len(models)
    r0 = np.zeros(m)
    wc = np.zeros(m)
    wb = np.ones(m)
    sk = np.zeros(m)
    res = np.zeros(m)
    ir_si = np.zeros(m)
    for i, fm in enumerate(models):
        if not fm.burnable:
            continue
        loads = np.array([fm.load_1h, fm.load_10h, fm.load_100h]) * TONS_PER_ACRE_TO_LB_FT2
        savs = np.array([fm.sav_1h, SAV_10H, SAV_100H])
        area = loads * savs / PARTICLE_DENSITY_LB_FT3
        f = area / area.sum()
        sigma = float((f * savs).sum())  # characteristic SAV, eq. 72
        w0 = float(loads.sum())
        wn = float((f * loads).sum()) * (1.0 - MINERAL_TOTAL)  # net load, area-weighted
        rho_b = w0 / fm.depth_ft
        beta = rho_b / PARTICLE_DENSITY_LB_FT3
        beta_op = 3.348 * sigma**-0.8189
        gmax = sigma**1.5 / (495.0 + 0.0594 * sigma**1.5)
        a = 133.0 * sigma**-0.7913
        ratio = beta / beta_op
        gamma = gmax * ratio**a * np.exp(a * (1.0 - ratio))
        rm = min(moisture / fm.moisture_ext, 1.0)
        eta_m = 1.0 - 2.59 * rm + 5.11 * rm**2 - 3.52 * rm**3
        eta_s = min(0.174 * MINERAL_EFFECTIVE**-0.19, 1.0)
        ir = gamma * wn * HEAT_CONTENT_BTU_LB * eta_m * eta_s  # Btu / ft^2 / min
        xi = np.exp((0.792 + 0.681 * sigma**0.5) * (beta + 0.1)) / (192.0 + 0.2595 * sigma)
        eps = np.exp(-138.0 / sigma)
        q_ig = 250.0 + 1116.0 * moisture
        r0[i] = max(ir * xi / (rho_b * eps * q_ig), 0.0) * FT_PER_MIN_TO_M_S
        c = 7.47 * np.exp(-0.133 * sigma**0.55)
        wb[i] = 0.02526 * sigma**0.54
        e = 0.715 * np.exp(-3.59e-4 * sigma)
        wc[i] = c * ratio**-e
        sk[i] = 5.275 * beta**-0.3
        res[i] = 384.0 / fm.sav_1h * 60.0
        ir_si[i] = ir * 1055.06 / (0.092903 * 60.0) / 1000.0  # Btu/ft^2/min -> kW/m^2
    return RothermelParams(r0, wc, wb, sk, res, ir_si)


def wind_factor(params: RothermelParams, midflame_m_s: np.ndarray | float) -> np.ndarray:
    """phi_w [M] (or broadcast) for a midflame wind speed in m/s (0 for no wind)."""
    u_ft_min = np.maximum(np.asarray(midflame_m_s, dtype=np.float64), 0.0) / FT_PER_MIN_TO_M_S
    return params.wind_c * u_ft_min**params.wind_b


def slope_factor(params: RothermelParams, tan_slope: np.ndarray | float) -> np.ndarray:
    """phi_s for tan(slope) (uphill only: downhill spread gets none in Rothermel's model)."""
    t = np.maximum(np.asarray(tan_slope, dtype=np.float64), 0.0)
    return params.slope_k * t * t
