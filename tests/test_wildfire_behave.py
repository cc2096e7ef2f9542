"""`firenav.wildfire.fuels.spread_rates` against the U.S. Forest Service's Behave engine (the C++ core of
BehavePlus, through pyrothermel 0.1.4, the `behave` extra; `pip install -e ".[dev]"` installs it).

Grid: every shipped model (Anderson's 13, Scott & Burgan's 40) by its number in Behave's own fuel table, Scott &
Burgan's moisture scenarios D1L1 (very low), D2L2 (low), D3L3 (moderate), D4L4 (high), midflame winds 0-10 mi/h
blowing straight upslope, slopes 0-60 %. Head (Behave's wind limit on: it is always on there) within 5 %, flank
and back (Behave's rates in the direction of interest 90 and 180 degrees from the head, from the ignition point)
within 20 %; absolute 1e-5 m/s where Behave's rate is below 1e-4 m/s. About 2,500 cases, under a second."""

from __future__ import annotations

import numpy as np
import pytest

from firenav.wildfire.fuels import (
    BURNABLE_MODELS,
    FT_PER_MIN_TO_M_S,
    FUEL_MODELS,
    MOISTURE_SCENARIOS,
    MPH_TO_M_S,
    spread_rates,
)

pyrothermel = pytest.importorskip("pyrothermel", reason="the behave extra (pyrothermel) is not installed")
behave_core, modes, units = pyrothermel.behave_core, pyrothermel.modes, pyrothermel.units

WINDS_MPH = np.array([0.0, 1.0, 2.5, 5.0, 7.5, 10.0])
SLOPES_PCT = np.array([0.0, 15.0, 30.0, 60.0])


class Behave:
    """One Behave run object (its own standard fuel model table), fed through the direct bindings."""

    def __init__(self) -> None:
        # the run keeps C++ references to these: hold them for its lifetime
        self.fuel_models = behave_core.FuelModels()
        self.species = behave_core.SpeciesMasterTable()
        self.run = behave_core.BehaveRun(self.fuel_models, self.species)
        self.s = self.run.surface

    def rates(self, number: int, m, mph: float, slope_pct: float) -> tuple[float, float, float]:
        """(head, flank, back) m/s, wind blowing upslope."""
        s = self.s
        frac, ftm = units.FractionUnits.Fraction, units.SpeedUnits.FeetPerMinute
        s.updateSurfaceInputs(
            number, m.d1, m.d10, m.d100, m.lh, m.lw, frac, mph, units.SpeedUnits.MilesPerHour,
            modes.WindHeightInputMode.DirectMidflame, 0.0, modes.WindAndSpreadOrientationMode.RelativeToUpslope,
            float(np.degrees(np.arctan(slope_pct / 100.0))), units.SlopeUnits.Degrees, 0.0, 0.0, frac,
            0.0, units.LengthUnits.Feet, 0.0, frac,
        )  # fmt: skip
        s.doSurfaceRunInDirectionOfMaxSpread()
        head = s.getSpreadRate(ftm)
        d = s.getDirectionOfMaxSpread()
        out = [head]
        for off in (90.0, 180.0):
            s.doSurfaceRunInDirectionOfInterest(d + off, modes.SurfaceFireSpreadDirectionMode.FromIgnitionPoint)
            out.append(s.getSpreadRateInDirectionOfInterest(ftm))
        return tuple(v * FT_PER_MIN_TO_M_S for v in out)


@pytest.fixture(scope="module")
def behave() -> Behave:
    return Behave()


def test_behave_knows_every_shipped_model_with_our_loads(behave):
    fm = behave_core.FuelModels()
    lb = units.LoadingUnits.TonsPerAcre
    for n in BURNABLE_MODELS:
        ours = FUEL_MODELS[n]
        assert fm.getFuelCode(n) == ours.code
        got = [fm.getFuelLoadOneHour(n, lb), fm.getFuelLoadTenHour(n, lb), fm.getFuelLoadHundredHour(n, lb)]
        got += [fm.getFuelLoadLiveHerbaceous(n, lb), fm.getFuelLoadLiveWoody(n, lb)]
        want = [ours.load_1h, ours.load_10h, ours.load_100h, ours.load_lh, ours.load_lw]
        assert got == pytest.approx(want, rel=0.02, abs=0.002), ours.code  # Behave stores lb/ft^2 to 3 decimals
        assert fm.getFuelbedDepth(n, units.LengthUnits.Feet) == pytest.approx(ours.depth_ft), ours.code
        assert fm.getMoistureOfExtinctionDead(n, units.FractionUnits.Fraction) == pytest.approx(ours.moisture_ext)


@pytest.mark.parametrize("scenario", list(MOISTURE_SCENARIOS))
def test_spread_rates_match_behave_over_the_grid(behave, scenario):
    m = MOISTURE_SCENARIOS[scenario]
    w, s = np.meshgrid(WINDS_MPH, SLOPES_PCT, indexing="ij")
    worst = {"head": 0.0, "flank": 0.0, "back": 0.0}
    limited = 0
    for n in BURNABLE_MODELS:
        ours = spread_rates(n, m, w * MPH_TO_M_S, s)  # vectorised over the wind x slope grid
        ref = np.array([[behave.rates(n, m, a, b) for b in SLOPES_PCT] for a in WINDS_MPH])
        limited += int(np.sum(ours.wind_limited))
        for j, (key, tol) in enumerate((("head", 0.05), ("flank", 0.20), ("back", 0.20))):
            got, want = np.asarray(ours[key]), ref[..., j]
            small = want < 1e-4
            assert np.all(np.abs(got - want)[small] <= 1e-5), (FUEL_MODELS[n].code, scenario, key)
            rel = np.abs(got[~small] / want[~small] - 1.0)
            if rel.size:
                worst[key] = max(worst[key], float(rel.max()))
                assert rel.max() <= tol, (FUEL_MODELS[n].code, scenario, key, float(rel.max()))
    # Behave agrees far inside the tolerances: the residue is its table's rounding of loads to 0.001 lb/ft^2
    assert max(worst.values()) < 0.01, worst
    if scenario == "D1L1":
        assert limited > 0  # the grid does reach the wind limit, so the cap is checked too
