"""Breathing-apparatus air as a hard clock: how long it lasts, when the low-air alarm sounds, when to turn back.

Figures (../shared/reference/firefighter-guidance.md, "Air is a hard clock"):
- a "30-minute" cylinder holds about 1,700 L of air and at a working rate of about 100 L/min lasts roughly
  17 minutes, not 30 (Bernzweig, "Time in a Bottle");
- NFPA 1981 (2013 edition) puts the low-air alarm at 33 % of cylinder capacity (it was 25 %);
- NFPA 1404: be out before the reserve is used. The reserve here is the alarm's 33 %: the air above it must
  cover the way out, so `margin_s` is the time of air above the reserve minus the time to walk out.

The consumption rate is re-estimated from the gauge readings once they span `estimate_after_s` (a person
working hard breathes more), clamped to [min_rate, max_rate] so a noisy gauge cannot make it absurd.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field


@dataclass(frozen=True)
class AirModel:
    """Cylinder and breathing figures."""

    cylinder_l: float = 1700.0
    """Free air in a full "30-minute" cylinder, litres (Bernzweig)."""
    consumption_l_min: float = 100.0
    """Working consumption rate, litres per minute (Bernzweig), until readings give a better estimate."""
    alarm_fraction: float = 0.33
    """Low-air alarm threshold, fraction of the cylinder (NFPA 1981, 2013 edition)."""
    min_rate_l_min: float = 40.0
    """Lowest credible estimated rate (at rest), L/min (an assumption)."""
    max_rate_l_min: float = 200.0
    """Highest credible estimated rate (maximal work), L/min (an assumption)."""
    estimate_after_s: float = 60.0
    """Readings must span this long before the rate is estimated from them."""
    warn_margin_s: float = 60.0
    """Warn when the air above the reserve will cover the way out by less than this."""

    def __post_init__(self) -> None:
        if self.cylinder_l <= 0 or self.consumption_l_min <= 0:
            raise ValueError("cylinder_l and consumption_l_min must be > 0")
        if not 0.0 < self.alarm_fraction < 1.0:
            raise ValueError(f"alarm_fraction must be in (0, 1), got {self.alarm_fraction!r}")


@dataclass
class AirClock:
    """Tracks the gauge and answers: alarm? seconds of air left above the reserve after walking out?"""

    model: AirModel = field(default_factory=AirModel)
    readings: deque = field(default_factory=lambda: deque(maxlen=240))
    fraction: float | None = None

    def read(self, time_s: float, fraction: float | None) -> None:
        if fraction is None:
            return
        self.fraction = float(fraction)
        self.readings.append((float(time_s), float(fraction)))

    @property
    def rate_l_min(self) -> float:
        """Consumption rate: from the readings once they span long enough, else the model's figure."""
        m = self.model
        if len(self.readings) >= 2:
            (t0, f0), (t1, f1) = self.readings[0], self.readings[-1]
            if t1 - t0 >= m.estimate_after_s and f0 >= f1:
                rate = (f0 - f1) * m.cylinder_l / ((t1 - t0) / 60.0)
                return min(max(rate, m.min_rate_l_min), m.max_rate_l_min)
        return m.consumption_l_min

    @property
    def alarm(self) -> bool:
        """The NFPA 1981 low-air alarm would sound (air at or below 33 % of the cylinder)."""
        return self.fraction is not None and self.fraction <= self.model.alarm_fraction

    def seconds_above_reserve(self) -> float | None:
        if self.fraction is None:
            return None
        m = self.model
        return (self.fraction - m.alarm_fraction) * m.cylinder_l / self.rate_l_min * 60.0

    def margin_s(self, time_to_exit_s: float | None) -> float | None:
        """Air above the reserve left on reaching the exit, in seconds (negative: turn back overdue)."""
        above = self.seconds_above_reserve()
        if above is None or time_to_exit_s is None:
            return None
        return above - float(time_to_exit_s)
