"""Physical constants of the grid fire model, in SI units, with their sources.

The model is a cellular automaton, not CFD: one fire step is `dt_s` seconds; heat and smoke move between
neighbouring open cells by explicit diffusion, with weights chosen so every update is a convex combination
(temperatures therefore stay between ambient and flame temperature, smoke between 0 and `smoke_max`).
Sources are in ../shared/reference/fire-and-safety.md.
"""

from __future__ import annotations

from dataclasses import astuple, dataclass

import numpy as np


@dataclass(frozen=True)
class FireParams:
    """Constants of the fire, heat and smoke model."""

    dt_s: float = 1.0
    """Seconds of simulated time per fire step."""
    ambient_c: float = 20.0
    """Ambient temperature, deg C."""
    flame_c: float = 850.0
    """Temperature a burning cell relaxes to, deg C (room fires reach 1071 C at peak: Bwalya et al. 2015)."""
    hrr_mw_per_m2: float = 0.25
    """Heat release rate per m^2 of burning floor, MW (dwelling design value 250 kW/m^2, EN 1991-1-2 Annex E)."""
    ignition_c: float = 300.0
    """Gas temperature above which a fuelled cell can ignite without flame contact (wood about 300 C, NUREG-1805)."""
    flame_heating: float = 0.35
    """Fraction of the gap to flame temperature a burning cell closes per step."""
    heat_diffusion: float = 0.1
    """Heat exchange weight per open neighbour per step (<= 0.1 keeps the update convex with 5 neighbours)."""
    heat_loss: float = 0.015
    """Fraction of the excess over ambient lost per step to the structure and outside."""
    wall_heating: float = 0.05
    """Heat exchange weight per open neighbour of a wall or window surface (it passes nothing through)."""
    buoyancy: float = 0.08
    """Extra upward exchange weight through stairwells for heat and smoke (hot gas rises)."""
    spread_prob: float = 0.08
    """Ignition probability per burning 4-neighbour per step (PyroRL-style 1 - prod(1 - lambda); scaled up from
    its 0.094 for a 1 m cell and 1 s step: flame fronts cross a room at about 0.1 m/s)."""
    spread_up_prob: float = 0.45
    """Ignition probability per step of a stairs cell above a burning stairs cell (fire climbs stairwells)."""
    spread_down_prob: float = 0.04
    """Ignition probability per step of a stairs cell below a burning stairs cell."""
    heat_ignition_prob: float = 0.1
    """Ignition probability per step of a fuelled cell whose gas is above `ignition_c`."""
    soot_k_per_s: float = 0.75
    """Extinction coefficient added per second by a burning cell, 1/m: soot yield 0.015 g/g at 250 kW/m^2 and
    17.5 MJ/kg into a 2.5 m high cell, times K_m = 8700 m^2/kg (FDS default)."""
    smoke_diffusion: float = 0.12
    """Smoke exchange weight per open neighbour per step."""
    smoke_leak: float = 0.01
    """Fraction of smoke lost per step through leaks everywhere."""
    exit_vent: float = 0.5
    """Fraction of smoke lost per step at an exit (open door to outside); windows hold no smoke at all."""
    smoke_max: float = 20.0
    """Cap on the extinction coefficient, 1/m (visibility 3/K = 0.15 m)."""

    def __post_init__(self) -> None:
        if self.dt_s <= 0:
            raise ValueError(f"FireParams.dt_s must be > 0, got {self.dt_s}")
        if 5 * self.heat_diffusion + self.buoyancy + self.heat_loss + self.flame_heating > 1.0:
            raise ValueError(
                "FireParams: heat weights must sum to <= 1 (5*heat_diffusion+buoyancy+heat_loss+flame_heating)"
            )
        if 5 * self.smoke_diffusion + self.buoyancy + self.smoke_leak > 1.0:
            raise ValueError("FireParams: smoke weights must sum to <= 1 (5*smoke_diffusion+buoyancy+smoke_leak)")

    def as_array(self) -> np.ndarray:
        """float64 vector in field order, for numba kernels (see `fire.kernels.P_*` indices)."""
        values = self.__dict__.get("_values")
        if values is None:  # astuple deep-copies every field: once per params object, not per reset
            values = astuple(self)
            object.__setattr__(self, "_values", values)
        return np.array(values, dtype=np.float64)


PARAM_FIELDS = tuple(FireParams.__dataclass_fields__)
