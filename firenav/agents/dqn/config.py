"""`DQNConfig`: every knob of DQN training, with the two presets `paper` and `fast`."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from firenav.agents.run_config import RunConfig, pick_preset

#: sensors an agent of knowledge tier 'observed' may read: its own cameras (thermal, depth and a helmet rgb camera;
#: not `semantic`, which no firefighter's kit provides), the target (pointgoal, target_view), the pre-incident plan
#: (waypoint), its suit sensors (vitals), its own memory of the fire it has seen (seen_fire, seen_waypoint) and
#: its pose. Never fire_waypoint (the whole current fire) or local_map (fire, heat and smoke seen through walls).
OBSERVED_SENSORS = frozenset(
    {"thermal", "depth", "rgb", "target_view", "pointgoal", "waypoint", "vitals", "seen_fire", "seen_waypoint", "pose"}
)


def sensor_tier(sensors: tuple[str, ...] | list[str]) -> str:
    """Knowledge tier of an agent that reads exactly `sensors` (`firenav.agents.base.tier_of_sensors`)."""
    from firenav.agents.base import tier_of_sensors

    return tier_of_sensors(tuple(sensors))


#: evaluation seeds of training runs start here (the benchmark harness uses 1_000_000+; training envs < 500_000)
EVAL_SEED_BASE = 500_000


@dataclass
class DQNConfig(RunConfig):
    """DQN hyper-parameters, network choice and environment settings of one training run."""

    name: str = "fast"
    """Preset this config started from ('paper' or 'fast')."""
    # --- environment ---------------------------------------------------------------------------------
    scenario: str = "paper"
    """Training building: 'paper', 'tiny', 'generated' (a new procedural building every episode) or a plan path."""
    coverage: tuple = (0.1, 0.8)
    """Fire coverage sampled uniformly per training episode from [lo, hi]."""
    train_episodes: str = "random"
    """'random' (start, target, heading and fire drawn freely) or 'certified' (drawn from a pool of episodes the
    oracle solves, over 8 levels spanning `coverage`: `firenav.bench.certify.training_pool`; fixed buildings)."""
    train_pool_per_level: int = 64
    """Certified training pool: episodes per coverage level (8 levels)."""
    sensors: tuple = ("local_map", "pointgoal", "waypoint")
    """Observation entries the network reads."""
    frame_key: str = "local_map"
    """The image-like entry that is frame-stacked (and, for the paper net, turned into backbone features)."""
    frame_stack: int = 1
    """Frames of `frame_key` stacked into the state (paper: 4); earlier frames never cross an episode start."""
    env_kwargs: dict = field(default_factory=dict)
    """Extra env keyword arguments shared by training, evaluation and the agent (e.g. camera_resolution)."""
    train_shaping: dict = field(
        default_factory=lambda: {"progress_coef": 0.1, "step_cost": 0.01, "near_fire_coef": 0.05, "bump_cost": 0.02}
    )
    """Reward shaping of the training envs only (evaluation uses the paper's sparse reward)."""
    generator: dict = field(default_factory=lambda: {"floors": 3, "height": 21, "width": 41})
    """`generate_building` arguments (size) for scenario 'generated'."""
    max_steps: int = 400
    """Episode length limit of training and evaluation envs."""
    num_envs: int = 32
    """Training envs stepped together through `firenav.make_vec`."""
    # --- network -------------------------------------------------------------------------------------
    network: str = "fast"
    """'fast' (small conv over local_map + MLP over vectors), 'paper' (frozen VGG-like backbone + Q-head) or
    'camera' (conv tower over stacked thermal frames + conv over seen_fire + MLP over vectors)."""
    hidden: int = 256
    """Width of the fast network's hidden layers."""
    dueling: bool = True
    """Dueling value/advantage head (fast network)."""
    backbone_path: str = ""
    """Backbone weights (.safetensors) for the paper network; '' = the shipped ones, else random (with a warning)."""
    # --- learning ------------------------------------------------------------------------------------
    total_frames: int = 600_000
    """Env frames (agent steps summed over envs) of the whole run."""
    gamma: float = 0.99
    """Discount factor."""
    n_step: int = 3
    """n-step returns (1 = the paper's one-step target); they stop at episode ends."""
    lr: float = 5e-4
    """Learning rate."""
    optimizer: str = "adam"
    """'adam' or 'rmsprop' (paper)."""
    batch_size: int = 128
    """Minibatch size (paper: 32)."""
    buffer_frames: int = 100_000
    """Replay memory capacity in frames (paper: 20,000)."""
    learning_starts: int = 5_000
    """Frames collected before the first update."""
    train_every: int = 64
    """Env frames between gradient updates (with num_envs envs, num_envs / train_every updates per vector step)."""
    updates_per_train: int = 1
    """Gradient updates each time training happens."""
    target_update_frames: int = 16_000
    """Frames between hard target-network syncs (0: no target network, bootstrap from the online net)."""
    double_dqn: bool = True
    """Double DQN: the online net picks the next action, the target net values it."""
    loss: str = "huber"
    """'huber' or 'mse' (paper: squared TD error)."""
    grad_clip: float = 10.0
    """Max gradient L2 norm (0: off)."""
    eps_start: float = 1.0
    """Initial exploration rate."""
    eps_end: float = 0.05
    """Final exploration rate."""
    eps_frames: int = 150_000
    """Frames over which epsilon decays linearly from eps_start to eps_end."""
    # --- learning from demonstrations (DQfD, Hester et al. 2018) -------------------------------------
    demo_expert: str = ""
    """Demonstrator: '' (off), 'fire_waypoint' (the route around the whole current fire: a privileged teacher),
    'seen_waypoint' (the route around the fire seen so far: a same-tier teacher), or a teacher agent
    ('forecast-replan', 'belief-replan[:K]': observed-tier planners, one per env); `firenav.agents.expert`."""
    demo_frames: int = 0
    """Frames of expert play collected (before RL) into a separate demonstration memory that is never overwritten."""
    demo_fraction: float = 0.25
    """Share of each RL minibatch drawn from the demonstration memory."""
    margin: float = 0.8
    """Large-margin l(a_E, a) of the supervised loss J_E = max_a[Q(s, a) + l(a_E, a)] - Q(s, a_E)."""
    margin_coef: float = 1.0
    """Weight lambda of J_E, applied to demonstration samples only."""
    pretrain_updates: int = 0
    """Gradient updates on demonstration data only (TD + margin loss) before RL starts."""
    demo_anneal_frames: int = 0
    """RL frames over which demo_fraction and margin_coef fade linearly to 0 (0 = never: a constant anchor)."""
    demo_datasets: tuple = ()
    """Minari demonstration datasets (`firenav play`, `firenav demos record`) that fill the demonstration memory
    instead of demo_expert's collection (`--demos A,B`; firenav.training.demonstrations.demo_memory)."""
    # --- bookkeeping ---------------------------------------------------------------------------------
    eval_every: int = 50_000
    """Frames between evaluations on the fixed evaluation seeds."""
    eval_episodes: int = 64
    """Evaluation episodes (spread evenly over eval_coverages)."""
    eval_coverages: tuple = (0.1, 0.3, 0.5, 0.7)
    """Fire coverages of the evaluation episodes."""
    eval_epsilon: float = 0.02
    """Exploration rate of evaluation and of the benchmark agent (breaks deterministic loops)."""
    save_every: int = 50_000
    """Frames between resumable snapshots (weights, optimizer, replay, env state, RNGs)."""
    log_every: int = 10_000
    """Frames between metrics.csv rows."""
    seed: int = 0
    """Seed of network init, exploration, replay sampling and training envs."""
    device: str = "auto"
    """'cpu', 'cuda' or 'auto'."""
    threads: int = 1
    """torch intra-op threads on CPU."""

    # ---------------------------------------------------------------------------------------------------
    def __post_init__(self) -> None:
        self._normalise_shared()
        self.demo_datasets = tuple(str(x) for x in self.demo_datasets)
        self._check_coverage()
        if self.network not in ("fast", "paper", "camera"):
            raise ValueError(f"network must be 'fast', 'paper' or 'camera', got {self.network!r}")
        if self.loss not in ("huber", "mse"):
            raise ValueError(f"loss must be 'huber' or 'mse', got {self.loss!r}")
        if self.optimizer not in ("adam", "rmsprop"):
            raise ValueError(f"optimizer must be 'adam' or 'rmsprop', got {self.optimizer!r}")
        if self.device not in ("cpu", "cuda", "auto"):
            raise ValueError(f"device must be 'cpu', 'cuda' or 'auto', got {self.device!r}")
        self._check_at_least(
            1, ("frame_stack", "n_step", "batch_size", "buffer_frames", "num_envs", "train_every", "total_frames")
        )
        if self.frame_key not in self.sensors:
            raise ValueError(f"frame_key {self.frame_key!r} must be one of sensors {self.sensors!r}")
        if self.demo_expert not in ("", "fire_waypoint", "seen_waypoint"):
            from firenav.agents.expert import AGENT_TEACHERS, is_agent_teacher

            if not is_agent_teacher(str(self.demo_expert)):
                raise ValueError(
                    f"demo_expert must be '', 'fire_waypoint', 'seen_waypoint' or a teacher agent "
                    f"({', '.join(AGENT_TEACHERS)}), got {self.demo_expert!r}"
                )
            from firenav.agents.base import make_agent

            make_agent(str(self.demo_expert))  # a bad ':K' fails here, naming the agent
        if self.demo_expert and int(self.demo_frames) < self.num_envs * (self.frame_stack + self.n_step + 1):
            raise ValueError(
                f"demo_expert {self.demo_expert!r} needs demo_frames >= "
                f"{self.num_envs * (self.frame_stack + self.n_step + 1)}, got {self.demo_frames!r}"
            )
        if not 0.0 <= self.demo_fraction < 1.0:
            raise ValueError(f"demo_fraction must be in [0, 1), got {self.demo_fraction!r}")
        if self.margin < 0 or self.margin_coef < 0 or int(self.pretrain_updates) < 0:
            raise ValueError("margin, margin_coef and pretrain_updates must be >= 0")
        if int(self.pretrain_updates) > 0 and not (self.demo_expert or self.demo_datasets):
            raise ValueError("pretrain_updates > 0 needs demonstrations (demo_expert or demo_datasets)")
        self._check_train_episodes()
        if self.train_episodes == "certified" and (
            self.scenario == "generated" or str(self.scenario).split(":", 1)[0] == "wildfire"
        ):
            raise ValueError("train_episodes 'certified' needs a fixed building (scenario paper, tiny or a plan path)")
        if int(self.train_pool_per_level) < 1 or int(self.demo_anneal_frames) < 0:
            raise ValueError("train_pool_per_level must be >= 1 and demo_anneal_frames >= 0")
        if not 0.0 < self.gamma <= 1.0:
            raise ValueError(f"gamma must be in (0, 1], got {self.gamma!r}")


def paper_config(**overrides: Any) -> DQNConfig:
    """The paper's setup (Algorithm 1 and its experiments section): 4 stacked 224x224 thermal frames through a
    frozen VGG-like backbone (4096-d each), 4x4096 -> 512, joined by the target observation (`target_view`,
    the thermal view from the target, through the same backbone: the paper's pi(s_i, s_t)) -> 5 Q-values;
    epsilon 1 -> 0.1 over 5,000 frames; replay of 20,000 frames; minibatch 32; squared TD error; RMSProp lr 1e-4;
    100,000 frames. Demonstrations in replay, as the paper's recorded user play: 8,000 frames of the
    `seen_waypoint` teacher (tier observed, the student's own tier) in a memory that is never overwritten, 1,000
    pretraining updates, then a quarter of each minibatch with DQfD's margin loss (the paper names no loss for
    them). One-step targets, no target network and no double DQN (the paper names none), no reward shaping."""
    cfg = DQNConfig(
        name="paper",
        sensors=("thermal", "target_view"),
        frame_key="thermal",
        frame_stack=4,
        env_kwargs={"camera_resolution": 224},
        train_shaping={},
        num_envs=4,
        network="paper",
        dueling=False,
        total_frames=100_000,
        gamma=0.99,
        n_step=1,
        lr=1e-4,
        optimizer="rmsprop",
        batch_size=32,
        buffer_frames=20_000,
        learning_starts=1_000,
        train_every=4,
        target_update_frames=0,
        double_dqn=False,
        loss="mse",
        grad_clip=0.0,
        eps_start=1.0,
        eps_end=0.1,
        eps_frames=5_000,
        demo_expert="seen_waypoint",
        demo_frames=8_000,
        demo_fraction=0.25,
        margin=0.8,
        margin_coef=1.0,
        pretrain_updates=1_000,
        eval_every=20_000,
        eval_episodes=16,
        save_every=20_000,
        log_every=2_000,
    )
    return cfg.replace(**overrides) if overrides else cfg


#: what `fast` adds to the DQNConfig defaults: learning from fire_waypoint demonstrations (DQfD)
FAST_DEMO = dict(
    sensors=("local_map", "pointgoal", "fire_waypoint"),
    demo_expert="fire_waypoint",
    demo_frames=50_000,
    demo_fraction=0.25,
    margin=0.8,
    margin_coef=1.0,
    pretrain_updates=5_000,
    eps_start=0.1,
    eps_end=0.02,
)


def fast_config(**overrides: Any) -> DQNConfig:
    """The fast default: local_map + pointgoal + fire_waypoint, small conv + MLP dueling net, double DQN, 3-step
    Huber targets, a target network, 32 envs, shaped training reward, and DQfD: 50,000 frames of the
    fire_waypoint expert in a demonstration memory, 5,000 pretraining updates on it, then a quarter of every
    minibatch from it with the large-margin loss (margin 0.8, weight 1); epsilon 0.1 -> 0.02 after pretraining.
    `DQNConfig()` itself has no demonstrations (the earlier default, sensors local_map + pointgoal + waypoint)."""
    cfg = DQNConfig(**FAST_DEMO)
    return cfg.replace(**overrides) if overrides else cfg


def camera_config(**overrides: Any) -> DQNConfig:
    """Tier 'observed' (what a firefighter has: thermal camera, target, pre-incident plan, own memory;
    ../shared/reference/perceiving-agent.md): 4 stacked 64x64 uint8 thermal frames, pointgoal, the plan's
    `waypoint`, the suit's `vitals`, the `seen_fire` crop and `seen_waypoint` (the route around the fire seen so
    far, what D* Lite follows), through the `camera` network. Asymmetric imitation ("learning by cheating",
    Chen et al. 2019): the
    `fire_waypoint` expert, which sees the whole current fire, acts in the training envs while the student's own
    observations are recorded (DQfD demonstration memory, pretraining with the margin loss), then double DQN on
    the shaped reward with a quarter of each minibatch from the demonstrations. Replay: 60,000 + 30,000 frames,
    about 0.5 GB (thermal uint8, seen_fire int8)."""
    cfg = DQNConfig(
        name="camera",
        sensors=("thermal", "pointgoal", "waypoint", "vitals", "seen_fire", "seen_waypoint"),
        frame_key="thermal",
        frame_stack=4,
        env_kwargs={"camera_resolution": 64},
        num_envs=32,
        network="camera",
        hidden=256,
        total_frames=300_000,
        buffer_frames=60_000,
        batch_size=64,
        learning_starts=2_000,
        train_every=64,
        target_update_frames=16_000,
        demo_expert="fire_waypoint",
        demo_frames=30_000,
        demo_fraction=0.25,
        margin=0.8,
        margin_coef=1.0,
        pretrain_updates=2_000,
        eps_start=0.1,
        eps_end=0.02,
        eps_frames=100_000,
        eval_every=50_000,
        eval_episodes=48,
        save_every=50_000,
        log_every=10_000,
    )
    return cfg.replace(**overrides) if overrides else cfg


#: what `paper-plus` changes in the paper's recipe, in order of size (each declared in the `dqn-paper-plus` card,
#: docs/CAMERA_AGENT.md "dqn-paper-plus"); everything else (network, backbone, optimiser, loss, targets, replay,
#: batch, reward, teacher) is `paper`'s
PAPER_PLUS_DEVIATIONS = (
    "inputs: pointgoal (4) and waypoint (7, the pre-incident plan's fire-ignoring route: no planner output) join "
    "target_view's 4,096 backbone features in the target branch (4,107 -> 64 instead of 4,096 -> 64); tier stays "
    "observed",
    "training episodes: the oracle-certified training pool (1,003 episodes, protocol seeds 1,000,000+, never a "
    "benchmark episode) instead of random draws, so the same-tier teacher's demonstrations are winnable episodes",
    "demonstrations: 16,000 frames of the same seen_waypoint teacher (paper preset: 8,000) and 5,000 pretraining "
    "updates (paper preset: 1,000)",
    "RL phase: epsilon 0.1 from the start (the paper's final value; the policy starts pretrained, so no decay "
    "from 1.0), and the frames the 2-core CPU allowed instead of 100,000 (the card's rl_frames)",
    "16 training envs batched through the frozen backbone (paper preset: 4); 1 torch thread (faster than 2 on the "
    "shared 2-core machine)",
)


def paper_plus_config(**overrides: Any) -> DQNConfig:
    """`dqn-paper-plus` (issue 24, section 4): the paper's network and training (`paper_config`) with the smallest
    declared deviations that make it navigate, `PAPER_PLUS_DEVIATIONS`: pointgoal and the plan's fire-ignoring
    `waypoint` beside `target_view`, certified training episodes, more demonstrations and pretraining from the
    same-tier `seen_waypoint` teacher, epsilon 0.1 after pretraining, 16 envs."""
    cfg = paper_config(
        name="paper-plus",
        sensors=("thermal", "target_view", "pointgoal", "waypoint"),
        train_episodes="certified",
        train_pool_per_level=128,
        num_envs=16,
        demo_frames=16_000,
        pretrain_updates=5_000,
        eps_start=0.1,
        eps_end=0.1,
        eps_frames=0,
        total_frames=20_000,
        eval_every=20_000,
        save_every=4_000,
        log_every=1_000,
        threads=1,
    )
    return cfg.replace(**overrides) if overrides else cfg


#: a preset's declared deviations from the recipe it is named after, copied into every model it trains (`deviations`)
PRESET_DEVIATIONS: dict[str, tuple[str, ...]] = {"paper-plus": PAPER_PLUS_DEVIATIONS}

PRESETS = {"paper": paper_config, "paper-plus": paper_plus_config, "fast": fast_config, "camera": camera_config}


def preset(name: str, **overrides: Any) -> DQNConfig:
    """A preset by name ('paper', 'paper-plus', 'fast' or 'camera'); ValueError naming it otherwise."""
    return pick_preset(PRESETS, name, "config", **overrides)
