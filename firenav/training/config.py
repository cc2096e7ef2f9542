"""`PPOConfig`: every knob of a PPO run, and the presets `rl-residual`, `rl-camera` and `rl-tiny`."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from firenav.agents.base import tier_of_sensors
from firenav.agents.run_config import RunConfig, pick_preset


@dataclass
class PPOConfig(RunConfig):
    """PPO hyper-parameters, network inputs and env settings of one run (CleanRL's ppo.py arguments)."""

    ALGO = "ppo"

    name: str = "rl-residual"
    """Preset this config started from."""
    scenario: str = "paper"
    """Training building: 'paper', 'tiny', a plan path (a fixed building) or 'generated' (procedural buildings,
    `firenav.world.generator`: with train_episodes 'random' a new one every training episode; with 'certified'
    the certified pool across train_pool_buildings generated buildings, each reset in its item's building)."""
    generator: dict = field(default_factory=lambda: {"floors": 3, "height": 21, "width": 41})
    """`generate_building` arguments (size) of scenario 'generated' (the paper building's 3 x 21 x 41)."""
    eval_scenario: str = ""
    """Building of the periodic certified evaluation: '' is the training scenario's, and 'paper' for
    'generated' (the held-out plans of the generalisation study are never selected on, docs/RL_AGENTS.md)."""
    coverage: tuple = (0.1, 0.8)
    """Fire coverage of training episodes, [lo, hi]."""
    train_episodes: str = "certified"
    """'certified' (drawn from the oracle-certified training pool, protocol seeds 1,000,000+) or 'random'."""
    train_pool_per_level: int = 32
    """Certified training pool: episodes per coverage level (8 levels)."""
    train_pool_buildings: int = 96
    """scenario 'generated' with train_episodes 'certified': generated buildings in the certified pool (building i
    is generator seed 5,000,000 + i, never an evaluation plan; `bench.certify.generated_training_pool`)."""
    train_pool_per_building: int = 8
    """scenario 'generated' with train_episodes 'certified': certified slots per building (each building at one of
    the 8 coverage levels, cycling; its slots are distinct targets)."""
    sensors: tuple = ("thermal", "seen_fire", "vitals", "pointgoal", "waypoint", "seen_waypoint")
    """Observation entries the network reads (its tier is theirs)."""
    teacher: str = "seen_waypoint"
    """Imitation teacher: 'seen_waypoint' (same tier), 'fire_waypoint' or 'oracle' (privileged: training only; the
    oracle knows the episode's actual future fire, firenav.training.oracle_teacher) or ''."""
    oracle_route: str = "seen_waypoint"
    """teacher 'oracle': the route vector whose action the label keeps wherever it still wins (and falls back to
    where nothing wins): 'seen_waypoint' (D* Lite's rule, rl-residual's prior) or 'waypoint'."""
    oracle_slack: int = 0
    """teacher 'oracle': keep the route's action when it still reaches the target within the oracle's fewest steps
    + oracle_slack; -1: whenever it still reaches it at all (the oracle departs only to save the episode)."""
    oracle_horizon: int = 0
    """teacher 'oracle': agent steps its programs look ahead from each episode's start (0: max_steps, exact; less is
    cheaper: states after it, and routes that win only after it, are labelled lost, i.e. with the route's action)."""
    oracle_labels: str = "action"
    """teacher 'oracle': 'action' (cross-entropy to one action: the route's where it wins within oracle_slack, else
    the oracle's) or 'set' (-log of the policy's mass on the set of actions that still win within oracle_slack:
    where the student cannot tell a flare-up is coming it learns the action most likely to keep the episode
    winnable given what it sees; DAgger's acting label stays 'action')."""
    oracle_departure_weight: float = 1.0
    """teacher 'oracle' with a residual prior: weight of the imitation loss on labels that depart from the prior's
    route (they are about 1 % of the labels; 1: unweighted)."""
    oracle_cache: int = 0
    """teacher 'oracle': tables of the last oracle_cache episodes kept (a certified pool's episodes come back; about
    13 MB each on the paper building at 400 steps). 0: none."""
    teacher_cut_off: str = "idle"
    """The teacher's action where its route is cut off (no path avoids the fire it knows of): 'idle' (wait, as
    the route-following agents do) or 'follow' (the fire-ignoring route's move, the vector's other entries).
    A student that cannot tell it is cut off learns to stall from 'idle' labels (docs/RL_AGENTS.md, round 3)."""
    camera_resolution: int = 32
    """Thermal frame side (the network reads 32 x 32)."""
    train_shaping: dict = field(
        default_factory=lambda: {"progress_coef": 0.1, "step_cost": 0.01, "near_fire_coef": 0.05, "bump_cost": 0.02}
    )
    """Reward shaping of the training envs only (evaluation uses the paper's sparse reward)."""
    timeout_cost: float = 0.0
    """Training only: subtracted from the reward of the step that runs out of max_steps (a truncation), so a
    timeout costs like fire (10: the paper's -10). Without it a hopeless random episode pays PPO to stall:
    wandering to the limit costs 400 x step_cost = -4 against the route's -10 of fire (docs/RL_AGENTS.md,
    round 2). 0: off (evaluation never has it)."""
    departure_cost: float = 0.0
    """Training only: subtracted on every step whose action differs from the teacher's (for rl-residual the
    seen_waypoint route's), a price on leaving the route that only a gain in outcome can pay. 0: off."""
    train_pool_focus: float = 0.0
    """Share of training episodes drawn from the focus list: the certified pool episodes the start's route rule
    (the `seen_waypoint` rule, rl-residual's untrained greedy policy) loses though the oracle wins them, where
    any gain must come from (firenav.training.focus; the rest are drawn from the whole pool). Needs
    train_episodes 'certified'. 0: off (every pool episode equally likely)."""
    max_steps: int = 400
    """Episode length limit."""
    num_envs: int = 64
    """Training envs stepped together in one native vector env."""
    num_steps: int = 32
    """Vector steps per rollout (a batch is num_envs * num_steps frames)."""
    hidden: int = 128
    """Width of the trunk's two hidden layers."""
    network: str = "ppo-small"
    """'ppo-small' (conv branches) or 'ppo-mlp' (thermal pooled to 8 x 8 and seen_fire flat into the MLP trunk:
    the CPU-sized one, firenav.agents.ppo)."""
    prior_scale: float = 0.0
    """Residual policy: logits += prior_scale * onehot(prior_sensor route's action) (0: off; needs prior_sensor)."""
    critic: str = "shared"
    """'shared' (the value head on the policy's trunk) or 'separate' (ppo-mlp: the value has its own trunk of the
    same width, so value learning never moves the policy; firenav.agents.ppo)."""
    prior_sensor: str = "seen_waypoint"
    """Route vector of the residual prior: 'seen_waypoint' (D* Lite's rule) or 'waypoint' (the fire-ignoring
    pre-incident route: no planner output, rl-camera)."""
    total_frames: int = 1_000_000
    """RL frames (after imitation)."""
    bc_frames: int = 200_000
    """Imitation frames before RL (DAgger: the teacher acts with probability falling from 1 to 0)."""
    lr: float = 3e-4
    """Adam learning rate."""
    gamma: float = 0.99
    """Discount factor."""
    gae_lambda: float = 0.95
    """GAE lambda."""
    update_epochs: int = 2
    """Passes over each batch."""
    minibatch_size: int = 512
    """Frames per gradient step."""
    clip_coef: float = 0.2
    """PPO ratio clip."""
    ent_coef: float = 0.003
    """Entropy bonus."""
    vf_coef: float = 0.5
    """Value loss weight."""
    max_grad_norm: float = 0.5
    """Gradient L2 clip."""
    value_warmup_frames: int = 0
    """RL frames at the start of RL in which only the value learns (its head; with critic 'separate' its whole
    trunk) on rollouts of the frozen start policy, so the first PPO advantages come from a trained critic and
    not from a random one. They count in total_frames and rl_frames, not in updates. 0: off."""
    kl_coef: float = 0.0
    """Weight of an anchor KL(pi || pi_start) in the PPO loss, pi_start a frozen copy of the policy as RL
    began (for rl-residual: the route rule with its untrained head). It never fades: a departure must pay for
    itself in advantage. 0: off."""
    init: str = ""
    """Fine-tune (`firenav train --init`): start the network (policy and value, the separate critic included)
    from this checkpoint, a shipped agent name (rl-residual), a .safetensors file or a run directory; it must
    have this run's architecture. Adam starts fresh, and the KL anchor (kl_coef) is the loaded network as RL
    begins. '': the preset's own start."""
    checkpoint_every: int = 0
    """Also keep the network every checkpoint_every frames as checkpoints/frames_NNNNNNNNN.safetensors (for
    held-out curves of one run; best and last are kept anyway). 0: off."""
    target_kl: float = 0.0
    """Stop an update's remaining epochs once an epoch's mean approximate KL to the rollout's policy passes
    this (CleanRL's target_kl). 0: off."""
    bc_coef: float = 0.1
    """Weight of the imitation (cross-entropy to the teacher) loss during RL, fading to 0 over bc_anneal_frames."""
    bc_anneal_frames: int = 500_000
    """RL frames over which bc_coef fades to 0 (0: constant)."""
    eval_every: int = 200_000
    """Frames between certified evaluations."""
    eval_during_imitation: bool = False
    """Also evaluate every eval_every frames during imitation (and at its end); off: the first evaluation is at
    the end of imitation. Each evaluation during imitation rewrites checkpoints/pretrained.safetensors."""
    eval_episodes: int = 48
    """Certified evaluation episodes (spread over eval_coverages)."""
    eval_coverages: tuple = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8)
    """Coverages of the evaluation episodes."""
    save_every: int = 200_000
    """Frames between resumable snapshots."""
    log_every: int = 20_000
    """Frames between metrics.csv rows."""
    seed: int = 0
    """Seed of init, sampling and training envs."""
    threads: int = 1
    """torch intra-op threads."""
    double_buffer: bool = False
    """Sample from two vector envs of num_envs / 2, each one's step in its own worker thread while the network
    acts on the other (docs/PERFORMANCE.md); deterministic and resumable, but another random stream than off."""
    time_limit_s: float = 0.0
    """Stop (with a final evaluation and snapshot) once the run's wall-clock passes this (0: no limit); a
    resumed run may raise it. For fixed-budget comparisons and for a shared machine."""

    def __post_init__(self) -> None:
        self._normalise_shared()
        self._check_coverage()
        if self.teacher not in ("", "seen_waypoint", "fire_waypoint", "oracle"):
            raise ValueError(f"teacher must be '', 'seen_waypoint', 'fire_waypoint' or 'oracle', got {self.teacher!r}")
        if self.oracle_route not in ("seen_waypoint", "waypoint"):
            raise ValueError(f"oracle_route must be 'seen_waypoint' or 'waypoint', got {self.oracle_route!r}")
        if isinstance(self.oracle_slack, bool) or not isinstance(self.oracle_slack, int) or self.oracle_slack < -1:
            raise ValueError(f"oracle_slack must be an int >= -1, got {self.oracle_slack!r}")
        for name in ("oracle_horizon", "oracle_cache"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise ValueError(f"{name} must be an int >= 0, got {v!r}")
        if self.oracle_labels not in ("action", "set"):
            raise ValueError(f"oracle_labels must be 'action' or 'set', got {self.oracle_labels!r}")
        w = self.oracle_departure_weight
        if isinstance(w, bool) or not isinstance(w, (int, float)) or not 1.0 <= float(w) < float("inf"):
            raise ValueError(f"oracle_departure_weight must be a number >= 1, got {w!r}")
        if float(w) != 1.0 and not (self.teacher == "oracle" and self.prior_scale > 0):
            raise ValueError(
                "oracle_departure_weight != 1 needs teacher 'oracle' and a residual prior (prior_scale > 0)"
            )
        if self.oracle_horizon > self.max_steps:
            raise ValueError(f"oracle_horizon ({self.oracle_horizon}) cannot exceed max_steps ({self.max_steps})")
        if self.teacher_cut_off not in ("idle", "follow"):
            raise ValueError(f"teacher_cut_off must be 'idle' or 'follow', got {self.teacher_cut_off!r}")
        if self.prior_sensor not in ("seen_waypoint", "waypoint"):
            raise ValueError(f"prior_sensor must be 'seen_waypoint' or 'waypoint', got {self.prior_sensor!r}")
        if self.prior_scale > 0 and self.prior_sensor not in self.sensors:
            raise ValueError(f"prior_scale > 0 needs the prior_sensor {self.prior_sensor!r} among the sensors")
        self._check_train_episodes()
        self._check_at_least(1, ("train_pool_buildings", "train_pool_per_building"))
        if self.scenario == "generated" and self.train_episodes == "certified" and float(self.train_pool_focus) > 0:
            raise ValueError(
                "train_pool_focus needs a fixed building (its focus list is played on one); scenario 'generated' "
                "with a certified pool across buildings takes train_pool_focus 0"
            )
        if self.eval_scenario == "generated":
            raise ValueError("eval_scenario must be a fixed building ('paper', 'tiny' or a plan path), not 'generated'")
        if not isinstance(self.generator, dict) or set(self.generator) - {"floors", "height", "width"}:
            raise ValueError(f"generator takes floors, height and width, got {self.generator!r}")
        if "fire_waypoint" in self.sensors or "local_map" in self.sensors:
            raise ValueError("PPO agents are observed-tier: fire_waypoint / local_map cannot be network inputs")
        tier_of_sensors(self.sensors)  # ValueError for an unknown sensor
        if int(self.camera_resolution) != 32 and "thermal" in self.sensors:
            raise ValueError(
                f"the PPO network reads 32 x 32 thermal frames, got camera_resolution {self.camera_resolution}"
            )
        self._check_at_least(1, ("num_envs", "num_steps", "minibatch_size", "update_epochs", "hidden", "eval_episodes"))
        self._check_at_least(0, ("total_frames", "bc_frames", "bc_anneal_frames"))
        for name in ("timeout_cost", "departure_cost"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.0 <= float(v) < float("inf"):
                raise ValueError(f"{name} must be a number >= 0, got {v!r}")
        if float(self.departure_cost) > 0 and not self.teacher:
            raise ValueError("departure_cost > 0 needs a teacher (departures are from the teacher's action)")
        if int(self.bc_frames) > 0 and not self.teacher:
            raise ValueError("bc_frames > 0 needs a teacher")
        if (self.num_envs * self.num_steps) % self.minibatch_size:
            raise ValueError(
                f"num_envs * num_steps ({self.num_envs * self.num_steps}) must be a multiple of minibatch_size "
                f"({self.minibatch_size})"
            )
        if self.critic not in ("shared", "separate"):
            raise ValueError(f"critic must be 'shared' or 'separate', got {self.critic!r}")
        if self.critic == "separate" and self.network != "ppo-mlp":
            raise ValueError("critic 'separate' needs network 'ppo-mlp'")
        self._check_at_least(0, ("value_warmup_frames", "checkpoint_every"))
        if not isinstance(self.init, str):
            raise ValueError(f"init must be a checkpoint path or agent name (a string), got {self.init!r}")
        for name in ("kl_coef", "target_kl"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.0 <= float(v) < float("inf"):
                raise ValueError(f"{name} must be a number >= 0, got {v!r}")
        f = self.train_pool_focus
        if isinstance(f, bool) or not isinstance(f, (int, float)) or not 0.0 <= float(f) < 1.0:
            raise ValueError(f"train_pool_focus must be a fraction in [0, 1), got {f!r}")
        if float(f) > 0 and self.train_episodes != "certified":
            raise ValueError("train_pool_focus > 0 needs train_episodes 'certified' (it draws from the pool)")
        if not isinstance(self.double_buffer, bool):
            raise ValueError(f"double_buffer must be true or false, got {self.double_buffer!r}")
        if self.double_buffer and int(self.num_envs) < 2:
            raise ValueError(f"double_buffer needs num_envs >= 2 (two halves), got {self.num_envs}")
        if not 0.0 < self.gamma <= 1.0 or not 0.0 <= self.gae_lambda <= 1.0:
            raise ValueError("gamma must be in (0, 1] and gae_lambda in [0, 1]")

    @property
    def batch(self) -> int:
        return int(self.num_envs * self.num_steps)

    @property
    def eval_building(self) -> str:
        """The fixed building the trainer's certified evaluation plays (`eval_scenario`)."""
        if self.eval_scenario:
            return self.eval_scenario
        return "paper" if self.scenario == "generated" else self.scenario


def residual_config(**overrides: Any) -> PPOConfig:
    """`rl-residual`: the same-tier route `seen_waypoint` plus thermal (32^2), seen_fire, vitals, pointgoal and
    waypoint; a residual policy whose untrained greedy action is the seen_waypoint route's (D* Lite's rule,
    prior_scale 3: the route's action has probability 0.83 before learning), and PPO learns when to depart."""
    cfg = PPOConfig(
        prior_scale=3.0,
        bc_frames=0,
        bc_coef=0.0,
        # CPU-sized (docs/PERFORMANCE.md): no convolution, 128 envs x 32 steps, minibatches of 1,024
        network="ppo-mlp",
        num_envs=128,
        num_steps=32,
        minibatch_size=1024,
        total_frames=10_000_000,
        # the prior already samples off-route 17 % of the time: a small entropy bonus (0.01 drove the entropy from
        # 0.54 to 1.08 nats in 262k frames); lr 1e-3 overfitted the 251 pool episodes within 1M frames (certified
        # evaluation 83.2 -> 72.6 %, 23 % departures): lr 3e-4 (docs/RL_AGENTS.md, round 2)
        ent_coef=0.003,
        lr=3e-4,
        # shaping that no episode can sum past the -10 of fire: potential-based progress plus small costs (a
        # near-fire term of 0.05 a step can reach -20 over 400 steps)
        train_shaping={
            "progress_coef": 0.1,
            "step_cost": 0.01,
            "near_fire_coef": 0.0,
            "bump_cost": 0.02,
            "heat_dose_coef": 0.0,
        },
        eval_every=500_000,
        eval_episodes=96,
        save_every=500_000,
        log_every=131_072,
    )
    return cfg.replace(**overrides) if overrides else cfg


def camera_config(**overrides: Any) -> PPOConfig:
    """`rl-camera`: no planner output (thermal, seen_fire, pointgoal, waypoint, vitals). A residual policy on the
    fire-ignoring pre-incident route (`waypoint`, prior_scale 3: the untrained greedy policy follows the plan's
    route into the fire), then DAgger imitation of the same-tier `seen_waypoint` teacher (D* Lite's route on the
    fire the agent's own camera has seen: the student reads that memory as the seen_fire crop, so the teacher's
    detours are explainable from its inputs), cut-off routes labelled with their fire-ignoring move, on 1,003
    certified training episodes; then PPO with the teacher's cross-entropy fading (docs/RL_AGENTS.md, round 3)."""
    cfg = PPOConfig(
        name="rl-camera",
        sensors=("thermal", "seen_fire", "pointgoal", "waypoint", "vitals"),
        teacher="seen_waypoint",
        # random episodes include hopeless ones, where the teacher is cut off and waits: 'idle' labels taught the
        # student to stall (pilots: 25 % with them, 43 % with 'follow' on certified episodes, docs/RL_AGENTS.md)
        teacher_cut_off="follow",
        train_pool_per_level=128,
        prior_scale=3.0,
        prior_sensor="waypoint",
        network="ppo-mlp",
        hidden=256,
        num_envs=128,
        num_steps=32,
        minibatch_size=1024,
        update_epochs=4,  # 2 epochs left imitation under-fitted (teacher agreement 0.86 vs 0.94 after 65k frames)
        lr=1e-3,
        bc_frames=1_000_000,
        bc_coef=0.5,
        bc_anneal_frames=2_000_000,
        total_frames=2_000_000,
        eval_every=500_000,
        eval_during_imitation=True,
        eval_episodes=96,
        save_every=500_000,
        log_every=65_536,
    )
    return cfg.replace(**overrides) if overrides else cfg


def tiny_config(**overrides: Any) -> PPOConfig:
    """A seconds-long run on the `tiny` building (tests): 16 envs, random episodes, no thermal."""
    cfg = PPOConfig(
        name="rl-tiny",
        scenario="tiny",
        train_episodes="random",
        sensors=("seen_fire", "pointgoal", "waypoint", "vitals"),
        teacher="seen_waypoint",
        max_steps=60,
        num_envs=16,
        num_steps=16,
        minibatch_size=128,
        total_frames=4096,
        bc_frames=1024,
        bc_anneal_frames=0,
        eval_every=10**9,
        eval_episodes=16,
        eval_coverages=(0.2, 0.5),
        save_every=10**9,
        log_every=1024,
    )
    return cfg.replace(**overrides) if overrides else cfg


def generated_residual_config(**overrides: Any) -> PPOConfig:
    """`rl-residual:generated`: rl-residual's recipe on a new generated building per training episode (random
    episodes), evaluated on the paper building's certified episodes (docs/RL_AGENTS.md, `:generated`)."""
    base = {"name": "rl-residual:generated", "scenario": "generated", "train_episodes": "random"}
    return residual_config(**{**base, **overrides})


def generated_camera_config(**overrides: Any) -> PPOConfig:
    """`rl-camera:generated`: rl-camera's recipe (waypoint prior, DAgger from seen_waypoint with 'follow'
    cut-off labels, then PPO) on generated buildings: since round 5 on the certified pool across 300 generated
    buildings (8 certified episodes each, 2,366 in all; `bench.certify.generated_training_pool`), where round 4's
    random generated episodes were mostly hopeless (docs/RL_AGENTS.md, "Round 5: a certified pool across
    buildings")."""
    base = {
        "name": "rl-camera:generated",
        "scenario": "generated",
        "train_episodes": "certified",
        "train_pool_buildings": 300,
        "train_pool_per_building": 8,
        "eval_every": 163_840,
        "save_every": 163_840,
        "log_every": 32_768,
    }
    return camera_config(**{**base, **overrides})


PRESETS = {
    "rl-residual": residual_config,
    "rl-camera": camera_config,
    "rl-tiny": tiny_config,
    "rl-residual:generated": generated_residual_config,
    "rl-camera:generated": generated_camera_config,
}


def preset(name: str, **overrides: Any) -> PPOConfig:
    return pick_preset(PRESETS, name, "PPO config", **overrides)
