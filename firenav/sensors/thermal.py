"""Thermal imaging camera model: 8-14 um band radiance, smoke, gain control with hysteresis, NETD noise.

Signal chain of one pixel (all in band exitance units, W/m^2 over 8-14 um; radiance is exitance / pi and the
factor cancels):

    S = tau * (eps * M(T_s) + (1 - eps) * M(T_r)) + (1 - tau) * M_gas

with M(T) the blackbody band exitance (Planck's law integrated numerically, tabulated over T), T_s the
temperature of the surface the ray hits, eps its emissivity (building materials 0.9-0.95, skin 0.98, glass
0.84: opaque at 8-14 um and partly reflective), T_r the gas in front of it (what the surface reflects),
tau = exp(-r_IR * integral K ds) the infrared transmission through smoke of visible extinction coefficient K
(soot extinction at 10 um is about 0.06-0.1 of the visible value, r_IR = 0.08 by default), and M_gas the
opacity-weighted band exitance of the hot gas along the ray, so smoke that is hot glows (add (1 - tau) L(T_gas)).
Sources: ../shared/reference/fire-and-safety.md ("Smoke and visibility", "Thermal imaging camera").

Display: the signal is read back as a blackbody-equivalent (apparent) temperature and mapped linearly to
grey over the current span, white-hot, saturating above it: high sensitivity 0-150 C, low sensitivity
0-650 C (firefighting cameras read up to 500-650 C and switch at roughly 95-180 C). Gain control is
automatic, per env, with hysteresis: a high-gain camera switches to low gain when more than
`switch_up_fraction` of the frame reads above the high span's top, and a low-gain camera switches back only
when that fraction falls below `switch_down_fraction`. The frame is shown in the gain chosen from its own
statistics and the previous state (the switch is immediate, and deciding twice on one frame is idempotent).

Noise: NETD-like white noise of `netd_k` kelvin (FLIR Lepton: NETD < 50 mK) added to the signal, drawn
counter-based from (episode seed, step, pixel) so the same episode gives the same frames.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numba as nb
import numpy as np

# --- Planck's law ----------------------------------------------------------------------------------------
_H = 6.62607015e-34  # J s
_C = 2.99792458e8  # m / s
_KB = 1.380649e-23  # J / K
_C1 = 2.0 * np.pi * _H * _C**2  # first radiation constant for exitance, W m^2
_C2 = _H * _C / _KB  # second radiation constant, m K

BAND_UM = (8.0, 14.0)
T_TABLE_MIN_C = -50.0
T_TABLE_STEP_C = 0.5
T_TABLE_MAX_C = 1600.0


def band_exitance(t_c: np.ndarray | float, band_um: tuple[float, float] = BAND_UM, n: int = 601) -> np.ndarray:
    """Blackbody exitance in the band (W/m^2) at temperatures t_c (deg C): Planck's law, Simpson's rule."""
    t_k = np.asarray(t_c, dtype=np.float64)[..., None] + 273.15
    if np.any(t_k <= 0):
        raise ValueError("band_exitance: temperatures must be above absolute zero")
    if n % 2 == 0:
        n += 1
    lam = np.linspace(band_um[0] * 1e-6, band_um[1] * 1e-6, n)
    spec = _C1 / lam**5 / np.expm1(_C2 / (lam * t_k))
    h = lam[1] - lam[0]
    w = np.ones(n)
    w[1:-1:2] = 4.0
    w[2:-1:2] = 2.0
    return (spec * w).sum(-1) * h / 3.0


EXITANCE_TABLE: np.ndarray = band_exitance(np.arange(T_TABLE_MIN_C, T_TABLE_MAX_C + 1e-9, T_TABLE_STEP_C))
"""float64 [N]: band exitance at T_TABLE_MIN_C + i * T_TABLE_STEP_C (W/m^2); 20 C ~ 155, 100 C ~ 430."""
EXITANCE_TABLE.setflags(write=False)
_T_GRID = T_TABLE_MIN_C + T_TABLE_STEP_C * np.arange(EXITANCE_TABLE.size)


@nb.njit(cache=True, nogil=True, inline="always")
def exitance_lookup(table: np.ndarray, t_c: float) -> float:
    """Band exitance at t_c (deg C), linear interpolation in `EXITANCE_TABLE` (clamped at its ends)."""
    x = (t_c - T_TABLE_MIN_C) * (1.0 / T_TABLE_STEP_C)
    n = table.shape[0]
    if x <= 0.0:
        return table[0]
    if x >= n - 1:
        return table[n - 1]
    i = int(x)
    a = x - i
    return table[i] + a * (table[i + 1] - table[i])


def exitance(t_c: np.ndarray | float) -> np.ndarray:
    """Band exitance (W/m^2) at t_c (deg C) from the table (vectorised)."""
    return np.interp(np.asarray(t_c, dtype=np.float64), _T_GRID, EXITANCE_TABLE)


def apparent_temperature(signal: np.ndarray | float) -> np.ndarray:
    """Blackbody-equivalent temperature (deg C) of a band-exitance signal (the inverse of `exitance`)."""
    return np.interp(np.asarray(signal, dtype=np.float64), EXITANCE_TABLE, _T_GRID)


# --- emissivity by rendered material (indexed by raycast.MAT_*) -------------------------------------------
#: 8-14 um emissivity: building materials 0.9-0.95, skin 0.98, glass 0.84 (fire-and-safety reference).
MATERIAL_EMISSIVITY = {
    "wall": 0.93,
    "floor": 0.94,
    "ceiling": 0.93,
    "door": 0.90,
    "window": 0.84,
    "furniture": 0.90,
    "stairs": 0.93,
    "exit": 0.93,
    "person": 0.98,
    "flame": 0.90,
    "outside": 1.0,
}

GAIN_HIGH = 0
GAIN_LOW = 1
GAIN_NAMES = ("high", "low")


@dataclass(frozen=True)
class ThermalModel:
    """Constants of the thermal camera."""

    ir_extinction_ratio: float = 0.08
    """Infrared (10 um) over visible smoke extinction: 0.06-0.1 (soot absorbs ~1/lambda, scatters little)."""
    high_span_c: tuple[float, float] = (0.0, 150.0)
    """High-sensitivity span (deg C), mapped to grey 0..255."""
    low_span_c: tuple[float, float] = (0.0, 650.0)
    """Low-sensitivity span (deg C)."""
    switch_up_fraction: float = 0.10
    """High -> low gain when more than this fraction of pixels reads above high_span_c[1]."""
    switch_down_fraction: float = 0.05
    """Low -> high gain only when that fraction falls below this (hysteresis)."""
    netd_k: float = 0.05
    """Noise equivalent temperature difference, K (0 disables the noise)."""
    lut_step: float = 0.25
    """Signal bin of the grey lookup tables, W/m^2 (about 0.1 K at room temperature)."""

    def __post_init__(self) -> None:
        for name in ("high_span_c", "low_span_c"):
            lo, hi = getattr(self, name)
            if not T_TABLE_MIN_C <= lo < hi <= T_TABLE_MAX_C:
                raise ValueError(
                    f"ThermalModel.{name} must be (lo, hi) with {T_TABLE_MIN_C} <= lo < hi <= {T_TABLE_MAX_C}, "
                    f"got {(lo, hi)!r}"
                )
        if not 0.0 <= self.switch_down_fraction <= self.switch_up_fraction <= 1.0:
            raise ValueError(
                "ThermalModel: need 0 <= switch_down_fraction <= switch_up_fraction <= 1, got "
                f"{self.switch_down_fraction!r}, {self.switch_up_fraction!r}"
            )
        if self.netd_k < 0:
            raise ValueError(f"ThermalModel.netd_k must be >= 0, got {self.netd_k!r}")
        if not 0.0 < self.ir_extinction_ratio <= 1.0:
            raise ValueError(f"ThermalModel.ir_extinction_ratio must be in (0, 1], got {self.ir_extinction_ratio!r}")
        if self.lut_step <= 0:
            raise ValueError(f"ThermalModel.lut_step must be > 0, got {self.lut_step!r}")

    @property
    def hot_signal(self) -> float:
        """Signal above which a pixel counts as 'above the high span' for gain control."""
        return float(exitance(self.high_span_c[1]))

    @property
    def noise_sigma(self) -> float:
        """Standard deviation of the noise in signal units: NETD times dM/dT at 30 C."""
        return float(self.netd_k * (exitance(30.5) - exitance(29.5)))

    def luts(self) -> tuple[np.ndarray, np.ndarray]:
        """(uint8 [2, N] grey of signal bin i for high / low gain, int64 [2] last bin worth reading per gain)."""
        return _luts(self.high_span_c, self.low_span_c, self.lut_step)


@lru_cache(maxsize=8)
def _luts(high: tuple[float, float], low: tuple[float, float], step: float) -> tuple[np.ndarray, np.ndarray]:
    top = float(exitance(max(high[1], low[1])))
    n = int(np.ceil(top / step)) + 2
    sig = (np.arange(n) + 0.5) * step
    t_app = apparent_temperature(sig)
    lut = np.empty((2, n), np.uint8)
    last = np.empty(2, np.int64)
    for g, (lo, hi) in enumerate((high, low)):
        lut[g] = np.clip(np.rint(255.0 * (t_app - lo) / (hi - lo)), 0, 255).astype(np.uint8)
        sat = np.flatnonzero(lut[g] == 255)
        last[g] = int(sat[0]) if sat.size else n - 1
    lut.setflags(write=False)
    return lut, last


NOISE_FIELD_BITS = 16
NOISE_FIELD: np.ndarray = np.random.default_rng(0x7E41A1).standard_normal(2**NOISE_FIELD_BITS).astype(np.float32)
"""float32 [65536]: fixed standard-normal draws. Pixel (y, x) of frame t reads entry o + x, with the offset o
hashed from (episode key, t, y): a counter-based Gaussian field that costs one load per pixel."""
NOISE_FIELD /= NOISE_FIELD.std()
NOISE_FIELD.setflags(write=False)


@nb.njit(cache=True, nogil=True, inline="always")
def mix64(z: np.uint64) -> np.uint64:
    """splitmix64 finaliser."""
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


def noise_key(episode_seed: int, view: int) -> np.uint64:
    """64-bit key of one env's thermal noise for an episode and a view (0 camera, 1 target view)."""
    z = np.uint64((int(episode_seed) * 0x9E3779B97F4A7C15 + 0x7E41A1 + view * 0x632BE59BD9B4E019) % 2**64)
    return np.uint64(_mix64_py(int(z)))


def _mix64_py(z: int) -> int:
    m = 2**64 - 1
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & m
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & m
    return z ^ (z >> 31)


@nb.njit(cache=True, nogil=True, inline="always")
def gain_update(state: int, hot_fraction: float, up: float, down: float) -> int:
    """The gain after seeing a frame with `hot_fraction` of its pixels above the high span (hysteresis)."""
    if state == GAIN_HIGH:
        return GAIN_LOW if hot_fraction > up else GAIN_HIGH
    return GAIN_HIGH if hot_fraction < down else GAIN_LOW


@nb.njit(cache=True, nogil=True, inline="always")
def map_frame(signal, out, gain, lut, last, inv_step, sigma, noise_field, key, t):
    """Grey uint8 `out` [H, W] of `signal` [W, H] (column-major scratch) in gain `gain`, noise added.

    Noise of row y in frame t: a contiguous run of `noise_field` from an offset hashed from (key, t, y).
    """
    nh, nw = out.shape
    tab = lut[gain]
    lmax = last[gain]
    span = np.uint64(noise_field.shape[0] - nw)
    base = mix64(key + np.uint64(t) * np.uint64(0x9E3779B97F4A7C15))
    for y in range(nh):
        oy = out[y]
        if sigma > 0.0:
            off = np.int64(mix64(base ^ (np.uint64(y) * np.uint64(0xD1B54A32D192ED03))) % span)
            for x in range(nw):
                i = int((signal[x, y] + sigma * noise_field[off + x]) * inv_step)
                if i < 0:
                    i = 0
                elif i > lmax:
                    i = lmax
                oy[x] = tab[i]
        else:
            for x in range(nw):
                i = int(signal[x, y] * inv_step)
                if i < 0:
                    i = 0
                elif i > lmax:
                    i = lmax
                oy[x] = tab[i]
