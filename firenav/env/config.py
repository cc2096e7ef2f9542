"""Every keyword argument of the firenav environments, validated in one place."""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from firenav.fire.params import FireParams


@dataclass
class EnvConfig:
    """Keyword arguments of `FireEnv`, `FireVectorEnv` and `make_vec` (all optional)."""

    plan: Any = "paper"
    """Building: 'paper', 'tiny' (built-ins), a plan file path, a `Building`, or None for a procedural one."""
    generator: dict = field(default_factory=lambda: {"seed": 0, "floors": 3, "height": 21, "width": 41})
    """`generate_building` arguments used when plan is None."""
    regenerate_each_episode: bool = False
    """With plan=None: draw a new procedural building (same size) at every reset, for generalisation."""
    fire_coverage: Any = 0.5
    """Requested burning fraction of floor area in [0, 1], or (lo, hi) to sample one per episode."""
    initial_fire_fraction: float = 0.5
    """Fraction of the requested coverage already burning when the agent starts."""
    ignitions: int | None = None
    """Ignition points per episode; None: max(1, round(10 * coverage))."""
    flareups: int = 2
    """Sudden new ignitions per episode."""
    flareup_on_route: bool = True
    """Place flare-ups on the start-to-target shortest route as it stood at step 0."""
    flareup_window: tuple = (3, 60)
    """Agent steps within which flare-ups happen."""
    fire_steps_per_agent_step: int = 1
    """Fire steps (1 s each by default) per agent step."""
    fire_params: FireParams = field(default_factory=FireParams)
    """Physical constants of the fire model."""
    max_steps: int = 400
    """Truncation: the episode ends as 'timeout' after this many agent steps."""
    sensors: tuple = ("pose", "pointgoal", "local_map")
    """Observation entries (see `firenav.sensors.available_sensors()`)."""
    local_map_radius: int = 5
    """local_map is (2 r + 1) x (2 r + 1) cells around the agent."""
    camera_resolution: Any = 64
    """Camera frames: an int for square frames or (H, W)."""
    camera_fov_deg: float = 90.0
    """Horizontal field of view of the cameras."""
    thermal_netd_k: float = 0.05
    """Thermal camera noise (NETD, kelvin; 0 for none); seeded, so frames stay reproducible."""
    target_reward: float = 10.0
    """Reward for reaching the target (paper: +10)."""
    fire_reward: float = -10.0
    """Reward for touching fire (paper: -10)."""
    incapacitated_reward: float = -10.0
    """Reward when the heat dose reaches incapacitation (FED >= 1)."""
    step_cost: float = 0.0
    """Shaping: subtracted every step (0: the paper's sparse reward)."""
    bump_cost: float = 0.0
    """Shaping: subtracted when a move or jump is blocked."""
    progress_coef: float = 0.0
    """Shaping: coef * (geodesic distance before - after), potential-based."""
    near_fire_coef: float = 0.0
    """Shaping: up to this much subtracted per step when fire is closer than near_fire_radius cells."""
    near_fire_radius: float = 2.0
    """Shaping: radius in cells of the near-fire penalty."""
    heat_dose_coef: float = 0.0
    """Shaping: coef * (heat dose gained in the step), FED units (10 spreads the -10 of incapacitation)."""
    render_mode: str | None = None
    """None, 'rgb_array' or 'human'."""
    render_scale: int = 8
    """Pixels per cell in the top-down render."""

    def __post_init__(self) -> None:
        from firenav.sensors import available_sensors

        lo, hi = self.coverage_range
        for v in (lo, hi):
            if not isinstance(v, (int, float, np.floating, np.integer)) or not 0.0 <= float(v) <= 1.0:
                raise ValueError(f"fire_coverage must be in [0, 1] (or a (lo, hi) pair within it), got {self.fire_coverage!r}")
        if lo > hi:
            raise ValueError(f"fire_coverage range must have lo <= hi, got {self.fire_coverage!r}")
        if isinstance(self.sensors, str):
            self.sensors = tuple(s.strip() for s in self.sensors.split(",") if s.strip())
        self.sensors = tuple(self.sensors)
        if not self.sensors:
            raise ValueError("sensors must name at least one sensor")
        known = available_sensors()
        for s in self.sensors:
            if s not in known:
                raise ValueError(f"unknown sensor {s!r} in sensors; available: {', '.join(sorted(known))}")
        if len(set(self.sensors)) != len(self.sensors):
            raise ValueError(f"sensors lists a sensor twice: {self.sensors!r}")
        if int(self.max_steps) < 1:
            raise ValueError(f"max_steps must be >= 1, got {self.max_steps!r}")
        if int(self.fire_steps_per_agent_step) < 1 or int(self.fire_steps_per_agent_step) != self.fire_steps_per_agent_step:
            raise ValueError(f"fire_steps_per_agent_step must be an int >= 1, got {self.fire_steps_per_agent_step!r}")
        if int(self.local_map_radius) < 1:
            raise ValueError(f"local_map_radius must be >= 1, got {self.local_map_radius!r}")
        if self.render_mode not in (None, "rgb_array", "human"):
            raise ValueError(f"render_mode must be None, 'rgb_array' or 'human', got {self.render_mode!r}")
        if self.regenerate_each_episode and self.plan is not None:
            raise ValueError("regenerate_each_episode=True needs plan=None (a procedural building)")
        if not 0.0 <= float(self.initial_fire_fraction) <= 1.0:
            raise ValueError(f"initial_fire_fraction must be in [0, 1], got {self.initial_fire_fraction!r}")
        if self.thermal_netd_k < 0:
            raise ValueError(f"thermal_netd_k must be >= 0, got {self.thermal_netd_k!r}")
        if self.near_fire_radius <= 0:
            raise ValueError(f"near_fire_radius must be > 0, got {self.near_fire_radius!r}")

    @property
    def coverage_range(self) -> tuple[float, float]:
        c = self.fire_coverage
        if isinstance(c, str):
            parts = c.split(":")
            try:
                vals = [float(x) for x in parts]
            except ValueError:
                raise ValueError(f"fire_coverage must be a number or 'lo:hi', got {c!r}") from None
            c = tuple(vals) if len(vals) == 2 else vals[0]
        if isinstance(c, (tuple, list)):
            if len(c) != 2:
                raise ValueError(f"fire_coverage range must be (lo, hi), got {c!r}")
            return float(c[0]), float(c[1])
        try:
            return float(c), float(c)
        except (TypeError, ValueError):
            raise ValueError(f"fire_coverage must be a number in [0, 1], got {c!r}") from None

    def reward_array(self) -> np.ndarray:
        return np.array(
            [self.target_reward, self.fire_reward, self.incapacitated_reward, self.step_cost, self.bump_cost,
             self.progress_coef, self.near_fire_coef, self.near_fire_radius, self.heat_dose_coef],
            dtype=np.float64,
        )

    @classmethod
    def from_kwargs(cls, **kwargs: Any) -> "EnvConfig":
        names = {f.name for f in fields(cls)}
        bad = sorted(set(kwargs) - names)
        if bad:
            raise TypeError(f"unknown environment argument(s) {', '.join(bad)}; known: {', '.join(sorted(names))}")
        return cls(**kwargs)
