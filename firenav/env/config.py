"""Every keyword argument of the firenav environments, validated in one place.

`EnvConfig` nests three sections, `fire` (`FireConfig`: what `FireScenario` is built from), `reward`
(`RewardConfig`, read by `env.reward.step_reward`) and `camera` (`CameraConfig`). The environments still take
flat keyword arguments (`FireEnv(fire_coverage=0.3, step_cost=0.01, camera_fov_deg=60)`), and a config reads
them back flat (`config.step_cost`): each section field's flat name is in its metadata (`flat`, else the field
name itself), and every key list below is derived from `dataclasses.fields()`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from firenav.env.reward import RewardParams
from firenav.fire.params import FireParams
from firenav.fire.scenario import FireScenario


def _flat(name: str) -> dict:
    return {"flat": name}


@dataclass
class FireConfig:
    """The episode's fire (fields shared with `FireScenario` keep its names)."""

    coverage: Any = field(default=0.5, metadata=_flat("fire_coverage"))
    """Requested burning fraction of floor area in [0, 1], or (lo, hi) / 'lo:hi' to sample one per episode."""
    initial_fraction: float = field(default=0.5, metadata=_flat("initial_fire_fraction"))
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
    params: FireParams = field(default_factory=FireParams, metadata=_flat("fire_params"))
    """Physical constants of the fire model."""

    @property
    def coverage_range(self) -> tuple[float, float]:
        """(lo, hi) of the requested coverage (lo == hi for a fixed one)."""
        c = self.coverage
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

    def scenario(self, coverage: float | None = None) -> FireScenario:
        """The `FireScenario` of these settings at `coverage` (default: the low end of the range)."""
        shared = {f.name: getattr(self, f.name) for f in fields(self) if f.name in _SCENARIO_FIELDS}
        shared["flareup_window"] = tuple(self.flareup_window)
        shared["fire_steps_per_agent_step"] = int(self.fire_steps_per_agent_step)
        return FireScenario(coverage=self.coverage_range[0] if coverage is None else float(coverage), **shared)

    def validate(self) -> None:
        lo, hi = self.coverage_range
        for v in (lo, hi):
            if not isinstance(v, (int, float, np.floating, np.integer)) or not 0.0 <= float(v) <= 1.0:
                raise ValueError(
                    f"fire_coverage must be in [0, 1] (or a (lo, hi) pair within it), got {self.coverage!r}"
                )
        if lo > hi:
            raise ValueError(f"fire_coverage range must have lo <= hi, got {self.coverage!r}")
        k = self.fire_steps_per_agent_step
        if int(k) < 1 or int(k) != k:
            raise ValueError(f"fire_steps_per_agent_step must be an int >= 1, got {k!r}")
        if not 0.0 <= float(self.initial_fraction) <= 1.0:
            raise ValueError(f"initial_fire_fraction must be in [0, 1], got {self.initial_fraction!r}")


_SCENARIO_FIELDS = frozenset(f.name for f in fields(FireScenario)) - {"coverage"}


@dataclass
class RewardConfig:
    """Reward weights (`env.reward.step_reward` sums them; the paper's reward is the first three)."""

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

    def params(self) -> RewardParams:
        """The weights as the step kernel's record (float64 each)."""
        return RewardParams(**{f.name: float(getattr(self, f.name)) for f in fields(self)})

    def validate(self) -> None:
        if self.near_fire_radius <= 0:
            raise ValueError(f"near_fire_radius must be > 0, got {self.near_fire_radius!r}")


@dataclass
class CameraConfig:
    """The first-person cameras (thermal, rgb, depth, semantic, target_view)."""

    resolution: Any = field(default=64, metadata=_flat("camera_resolution"))
    """Camera frames: an int for square frames or (H, W)."""
    fov_deg: float = field(default=90.0, metadata=_flat("camera_fov_deg"))
    """Horizontal field of view of the cameras."""
    thermal_netd_k: float = 0.05
    """Thermal camera noise (NETD, kelvin; 0 for none); seeded, so frames stay reproducible."""
    thermal_gain: str = "fixed"
    """'fixed' (default: 0-150 C / 0-650 C spans, surfaces at their cell's gas temperature) or 'auto' (scene-adaptive
    high-sensitivity gain and the surface contrasts that show a cold building; `firenav.sensors.thermal`)."""

    def validate(self) -> None:
        if self.thermal_netd_k < 0:
            raise ValueError(f"thermal_netd_k must be >= 0, got {self.thermal_netd_k!r}")
        if self.thermal_gain not in ("fixed", "auto"):
            raise ValueError(f"thermal_gain must be 'fixed' or 'auto', got {self.thermal_gain!r}")


#: the nested sections of EnvConfig and their dataclasses
SECTIONS: dict[str, type] = {"fire": FireConfig, "reward": RewardConfig, "camera": CameraConfig}


def section_keys(section: str) -> tuple[str, ...]:
    """The flat keyword names of one section's fields, in field order."""
    return tuple(f.metadata.get("flat", f.name) for f in fields(SECTIONS[section]))


#: flat keyword name -> (section, field name)
FLAT_KEYS: dict[str, tuple[str, str]] = {
    f.metadata.get("flat", f.name): (sec, f.name) for sec, cls in SECTIONS.items() for f in fields(cls)
}
FIRE_KEYS = section_keys("fire")
"""Flat names of the fire settings (fire_coverage, initial_fire_fraction, ..., fire_params)."""
REWARD_KEYS = section_keys("reward")
"""Flat names of the reward weights (target_reward, ..., heat_dose_coef)."""
CAMERA_KEYS = section_keys("camera")
"""Flat names of the camera settings (camera_resolution, camera_fov_deg, thermal_netd_k, thermal_gain)."""


@dataclass(init=False)
class EnvConfig:
    """Keyword arguments of `FireEnv`, `FireVectorEnv` and `make_vec` (all optional; flat names of the
    sections' fields are accepted too, see `FLAT_KEYS`)."""

    plan: Any = "paper"
    """Building: 'paper', 'tiny' (built-ins), a plan file path, a `Building`, or None for a procedural one."""
    generator: dict = field(default_factory=lambda: {"seed": 0, "floors": 3, "height": 21, "width": 41})
    """`generate_building` arguments used when plan is None."""
    regenerate_each_episode: bool = False
    """With plan=None: draw a new procedural building (same size) at every reset, for generalisation."""
    fire: FireConfig = field(default_factory=FireConfig)
    """The episode's fire."""
    max_steps: int = 400
    """Truncation: the episode ends as 'timeout' after this many agent steps."""
    sensors: tuple = ("pose", "pointgoal", "local_map")
    """Observation entries (see `firenav.sensors.available_sensors()`)."""
    local_map_radius: int = 5
    """local_map is (2 r + 1) x (2 r + 1) cells around the agent."""
    camera: CameraConfig = field(default_factory=CameraConfig)
    """The first-person cameras."""
    reward: RewardConfig = field(default_factory=RewardConfig)
    """Reward weights."""
    render_mode: str | None = None
    """None, 'rgb_array' or 'human'."""
    render_scale: int = 8
    """Pixels per cell in the top-down render."""

    def __init__(self, **kwargs: Any) -> None:
        own = {f.name: f for f in fields(self)}
        bad = sorted(k for k in kwargs if k not in own and k not in FLAT_KEYS)
        if bad:
            raise TypeError(f"unknown environment argument(s) {', '.join(bad)}; known: {', '.join(known_keys())}")
        for name, f in own.items():
            if name in kwargs:
                value = kwargs[name]
            elif f.default_factory is not dataclasses.MISSING:
                value = f.default_factory()
            else:
                value = f.default
            if name in SECTIONS:
                if isinstance(value, dict):
                    value = SECTIONS[name](**value)
                elif not isinstance(value, SECTIONS[name]):
                    raise TypeError(f"{name} must be a {SECTIONS[name].__name__} or a dict, got {type(value).__name__}")
                flat = {FLAT_KEYS[k][1]: v for k, v in kwargs.items() if k in FLAT_KEYS and FLAT_KEYS[k][0] == name}
                value = dataclasses.replace(value, **flat) if flat else dataclasses.replace(value)
            object.__setattr__(self, name, value)
        self.__post_init__()

    def __getattr__(self, name: str) -> Any:
        # only reached when normal lookup fails: the flat name of a section field
        loc = FLAT_KEYS.get(name)
        if loc is None or loc[0] not in self.__dict__:
            raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")
        return getattr(self.__dict__[loc[0]], loc[1])

    def __setattr__(self, name: str, value: Any) -> None:
        loc = FLAT_KEYS.get(name)
        if loc is not None:
            setattr(getattr(self, loc[0]), loc[1], value)
        else:
            object.__setattr__(self, name, value)

    def __post_init__(self) -> None:
        from firenav.sensors import available_sensors

        self.fire.validate()
        self.reward.validate()
        self.camera.validate()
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
        if int(self.local_map_radius) < 1:
            raise ValueError(f"local_map_radius must be >= 1, got {self.local_map_radius!r}")
        if self.render_mode not in (None, "rgb_array", "human"):
            raise ValueError(f"render_mode must be None, 'rgb_array' or 'human', got {self.render_mode!r}")
        if self.regenerate_each_episode and self.plan is not None:
            raise ValueError("regenerate_each_episode=True needs plan=None (a procedural building)")

    @property
    def coverage_range(self) -> tuple[float, float]:
        return self.fire.coverage_range

    def flat(self) -> dict[str, Any]:
        """Every setting under its flat keyword name (`EnvConfig(**config.flat())` == config)."""
        out = {f.name: getattr(self, f.name) for f in fields(self) if f.name not in SECTIONS}
        out.update({k: getattr(getattr(self, sec), name) for k, (sec, name) in FLAT_KEYS.items()})
        return out

    @classmethod
    def from_kwargs(cls, **kwargs: Any) -> EnvConfig:
        """`EnvConfig(**kwargs)`; unknown names raise a TypeError that lists the known ones."""
        return cls(**kwargs)


def known_keys() -> list[str]:
    """Every keyword the environments accept: EnvConfig's own fields and the sections' flat names."""
    return sorted({f.name for f in fields(EnvConfig)} | set(FLAT_KEYS))


#: EnvConfig fields that shape an episode's fire (the benchmark's fire fingerprint hashes them)
FIRE_FIELDS = (
    "initial_fire_fraction",
    "ignitions",
    "flareups",
    "flareup_on_route",
    "flareup_window",
    "fire_steps_per_agent_step",
    "fire_params",
    "max_steps",
)

#: env arguments that define a benchmark protocol's episodes: an agent's env_kwargs() may not change them
PROTOCOL_ENV_KEYS = frozenset(
    {"plan", "generator", "regenerate_each_episode", "fire_coverage", *FIRE_FIELDS, "sensors", "render_mode"}
)
