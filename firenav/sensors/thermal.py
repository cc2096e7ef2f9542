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
THERMAL_GAINS = ("fixed", "auto")
"""Values of ThermalModel.gain (the env's `thermal_gain`)."""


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
    gain: str = "fixed"
    """'fixed': the high span is the fixed 0-150 C (the default camera, every shipped agent's input). 'auto': the
    NFPA-1801-style camera of `auto_gain_frame`: in high sensitivity the span follows the scene (linear AGC
    with clipped tails, at least `auto_min_span_k` wide), and surfaces carry the apparent-temperature
    contrasts of `SURFACE_OFFSET_K` that make a cold building visible. Low sensitivity is the same in both."""
    auto_min_span_k: float = 4.0
    """'auto': narrowest high-sensitivity span (K), the camera's maximum gain (ASSUMPTION: 4 K, 80 NETDs)."""
    auto_tail_fraction: float = 0.01
    """'auto': fraction of pixels the AGC lets saturate at each end of the span (Lepton-style linear AGC)."""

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
        if self.gain not in THERMAL_GAINS:
            raise ValueError(f"ThermalModel.gain (thermal_gain) must be one of {THERMAL_GAINS}, got {self.gain!r}")
        if not 0.1 <= self.auto_min_span_k <= self.high_span_c[1] - self.high_span_c[0]:
            raise ValueError(f"ThermalModel.auto_min_span_k must be in [0.1, high span], got {self.auto_min_span_k!r}")
        if not 0.0 <= self.auto_tail_fraction < 0.5:
            raise ValueError(f"ThermalModel.auto_tail_fraction must be in [0, 0.5), got {self.auto_tail_fraction!r}")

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


# --- the 'auto' camera: surfaces that differ, and a gain that follows the scene ------------------------------
#: Apparent-temperature offset (K) of each cell kind's surfaces against the gas in the cell, for the 'auto'
#: camera. In the default camera every surface sits at its cell's gas temperature, so a cold building is an
#: isothermal enclosure: a blackbody cavity shows no contrast at any gain or emissivity (eps M + (1 - eps) M =
#: M). Real buildings are not isothermal, and firefighters' cameras in high sensitivity show their structure:
#: - window: the inside surface of glazing sits at T_i - (U / h_i) (T_i - T_e); EN ISO 6946 gives h_i = 1 / R_si
#:   = 7.7 W/m^2K, double glazing U ~ 2.8 W/m^2K, so with 15 K between inside and outside (the EN 13187 / ISO
#:   6781 condition for building thermography) the glass is ~5.5 K below the room: -5 K.
#: - exit: an exterior door (U ~ 2-3 W/m^2K by the same formula, plus outside air at the threshold): -4 K.
#: - stairs: stair cores are unheated protected shafts of concrete whose thermal mass lags the heated floors
#:   (ASSUMPTION): -3 K.
#: - floor (and ceiling; one temperature per cell): -1 K against walls; ASHRAE 55 / ISO 7730 allow up to 3 K of
#:   vertical air-temperature difference and floors read below mid-height walls (ASSUMPTION: the value).
#: - door (timber frame and lintel, a doorway's inter-room draught) +1.5 K, furniture (upholstery, an insulating
#:   low-effusivity surface that follows warm air and occupants) +1 K: ASSUMPTIONS, chosen only as plausible
#:   1-2 K contrasts of the kind timber and fabric show against masonry in building thermograms.
#: - wall: 0 (the reference); the person keeps raycast.PERSON_C. Burning cells show flames at flame temperature.
#: The offset is per cell (the renderer has one temperature per cell), so a doorway's floor shares its lintel's.
SURFACE_OFFSET_K = {
    "WALL": 0.0,
    "FLOOR": -1.0,
    "DOOR": 1.5,
    "FURNITURE": 1.0,
    "STAIRS_UP": -3.0,
    "STAIRS_DOWN": -3.0,
    "EXIT": -4.0,
    "WINDOW": -5.0,
}


def surface_offset_table() -> np.ndarray:
    """float64 [NUM_KINDS]: `SURFACE_OFFSET_K` indexed by CellKind value."""
    from firenav.world.cells import NUM_KINDS, CellKind

    tab = np.zeros(NUM_KINDS, np.float64)
    for name, dk in SURFACE_OFFSET_K.items():
        tab[CellKind[name]] = dk
    return tab


def apparent_surface_temp(temp: np.ndarray, kind: np.ndarray) -> np.ndarray:
    """The temperature field the 'auto' camera renders: each cell's temperature plus its kind's surface offset
    (same shape and dtype as `temp`)."""
    off = surface_offset_table().astype(temp.dtype)
    return np.ascontiguousarray(temp + off[kind])


@lru_cache(maxsize=8)
def bin_temperatures(step: float, top_c: float) -> np.ndarray:
    """float32 [N]: apparent temperature (C) at the lower edge of each signal bin of width `step` (W/m^2) up to
    top_c, so t(s) = tab[i] + (s / step - i) (tab[i + 1] - tab[i]) interpolates between edges."""
    n = int(np.ceil(float(exitance(top_c)) / step)) + 2
    tab = apparent_temperature(np.arange(n) * step).astype(np.float32)
    tab.setflags(write=False)
    return tab


@nb.njit(cache=True, nogil=True)
def auto_gain_frame(signal, out, tab, inv_step, sigma, noise_field, key, t, lo_c, hi_c, min_span, tail):
    """Grey uint8 `out` [H, W] of `signal` [W, H] through the 'auto' camera's high-sensitivity gain, noise
    added exactly as `map_frame` adds it. Returns the span's (low, high) in C.

    Linear automatic gain control, as in thermal cores such as FLIR Lepton (its linear AGC clips a fraction of the
    histogram at each end; a maximum gain bounds how far a flat scene is stretched): the apparent temperatures of
    the frame are histogrammed in 0.05 K bins over [lo_c, hi_c] (the high-sensitivity range), the span runs from
    the `tail` quantile to the 1 - `tail` quantile, widened about its middle to at least `min_span` K and kept
    inside [lo_c, hi_c], and grey is linear in apparent temperature over it, white-hot. ASSUMPTION: the span is
    recomputed per frame, without the temporal filter of real AGC (a step of the env is about a second).
    """
    nh, nw = out.shape
    ntab = tab.shape[0]
    ta = np.empty((nh, nw), np.float32)
    span = np.uint64(noise_field.shape[0] - nw)
    base = mix64(key + np.uint64(t) * np.uint64(0x9E3779B97F4A7C15))
    for y in range(nh):
        off = np.int64(mix64(base ^ (np.uint64(y) * np.uint64(0xD1B54A32D192ED03))) % span)
        for x in range(nw):
            s = signal[x, y]
            if sigma > 0.0:
                s += sigma * noise_field[off + x]
            q = s * inv_step
            if q < 0.0:
                q = 0.0
            i = int(q)
            if i >= ntab - 1:
                ta[y, x] = tab[ntab - 1]
            else:
                ta[y, x] = tab[i] + (q - i) * (tab[i + 1] - tab[i])
    nbins = int((hi_c - lo_c) / 0.05) + 1
    hist = np.zeros(nbins, np.int64)
    for y in range(nh):
        for x in range(nw):
            j = int((ta[y, x] - lo_c) * 20.0)
            if j < 0:
                j = 0
            elif j >= nbins:
                j = nbins - 1
            hist[j] += 1
    k = int(tail * nh * nw)
    acc = 0
    jlo = 0
    for j in range(nbins):
        acc += hist[j]
        if acc > k:
            jlo = j
            break
    acc = 0
    jhi = nbins - 1
    for j in range(nbins - 1, -1, -1):
        acc += hist[j]
        if acc > k:
            jhi = j
            break
    lo = lo_c + 0.05 * jlo
    hi = lo_c + 0.05 * (jhi + 1)
    if hi - lo < min_span:
        mid = 0.5 * (lo + hi)
        lo = mid - 0.5 * min_span
        hi = mid + 0.5 * min_span
    if lo < lo_c:
        hi += lo_c - lo
        lo = lo_c
    if hi > hi_c:
        lo -= hi - hi_c
        hi = hi_c
    if lo < lo_c:
        lo = lo_c
    scale = 255.0 / (hi - lo)
    for y in range(nh):
        oy = out[y]
        for x in range(nw):
            g = (ta[y, x] - lo) * scale + 0.5
            if g <= 0.0:
                oy[x] = 0
            elif g >= 255.0:
                oy[x] = 255
            else:
                oy[x] = np.uint8(g)
    return lo, hi


def auto_gain_batch(
    model: ThermalModel,
    sig: np.ndarray,
    out: np.ndarray,
    gain: np.ndarray,
    keys: np.ndarray,
    tick: np.ndarray,
    active: np.ndarray | None = None,
) -> None:
    """Re-grade in place the frames `out` [B, H, W] of the envs in high sensitivity (gain[b] == GAIN_HIGH) from their
    signal `sig` [B, W, H] with `auto_gain_frame` (the low-sensitivity frames keep their fixed 0-650 C span)."""
    tab = bin_temperatures(model.lut_step, max(model.high_span_c[1], model.low_span_c[1]))
    lo_c, hi_c = model.high_span_c
    sigma, inv = model.noise_sigma, 1.0 / model.lut_step
    for b in range(out.shape[0]):
        if gain[b] != GAIN_HIGH or (active is not None and not active[b]):
            continue
        auto_gain_frame(sig[b], out[b], tab, inv, sigma, NOISE_FIELD, np.uint64(keys[b]), int(tick[b]), lo_c, hi_c,
                        model.auto_min_span_k, model.auto_tail_fraction)  # fmt: skip
