"""DQN training, top to bottom in one place (CleanRL dqn.py style), with exact resume.

    collect: many envs through `firenav.make_vec` (SAME_STEP autoreset), epsilon-greedy on the online net
    store:   one single-frame slot per env step in `ReplayMemory` (backbone features for the paper net)
    learn:   every `train_every` frames a minibatch, n-step double-DQN TD targets from the target network,
             Huber or squared loss, gradient clipping, Adam or RMSProp
    track:   metrics.csv, tqdm bar (frames/s, epsilon, return, success), periodic evaluation on fixed seeds
             (EVAL_SEED_BASE + i, sparse paper reward), best checkpoint, learning_curve.png
    demos:   with cfg.demo_expert (DQfD, Hester et al. 2018): before RL, demo_frames of expert play go into a
             separate demonstration memory that is never overwritten; pretrain_updates updates on it alone, then
             every RL minibatch draws demo_fraction of its samples from it; demonstration samples add the
             large-margin loss J_E = max_a[Q(s, a) + margin 1(a != a_E)] - Q(s, a_E), weighted margin_coef
    resume:  a snapshot in DIR/state (weights, optimizer, replay .npz, demo .npz, env arrays, RNG states as JSON)

Run directory: config.json, metrics.csv, checkpoints/{best,last}.safetensors (+ .json), learning_curve.png,
state/ (resumable snapshot).

Phases of a run (each resumable from its snapshot): demonstration collection (new runs, in the constructor,
then a snapshot), pretraining on demonstrations (snapshots every PRETRAIN_SNAPSHOT_EVERY updates, an evaluation
at its end), RL to total_frames. `frames` counts RL frames only; demonstration frames are extra.
"""

from __future__ import annotations

import csv
import json
import math
import os
import shutil
import time
import warnings
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

import firenav
from firenav.agents.dqn.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from firenav.agents.dqn.config import EVAL_SEED_BASE, DQNConfig, sensor_tier
from firenav.agents.dqn.networks import FEATURE_DIM, VGGBackbone, architecture, architecture_hash, build_qnet
from firenav.agents.dqn.replay import FrameStacker, ReplayMemory, _decode, _encode

METRICS = (
    "frames",
    "updates",
    "episodes",
    "wall_s",
    "fps",
    "epsilon",
    "loss",
    "q_mean",
    "train_return",
    "train_success",
    "train_length",
    "eval_success",
    "eval_return",
    "eval_length",
    "best_eval_success",
    "margin_loss",
    "demo_accuracy",
    "pretrain_updates",
)
"""Columns of metrics.csv, in order (eval_* are empty on rows without an evaluation; margin_loss (J_E) and
demo_accuracy (share of demonstration samples whose greedy action is the expert's) are empty without demos)."""

PRETRAIN_SNAPSHOT_EVERY = 5_000
"""Pretraining updates between resumable snapshots."""


# --- small pure helpers (unit-tested) ------------------------------------------------------------------
def epsilon_at(frames: int, start: float, end: float, decay_frames: int) -> float:
    """Linear decay from `start` to `end` over the first `decay_frames` frames, then `end`."""
    if decay_frames <= 0 or frames >= decay_frames:
        return float(end)
    return float(start + (end - start) * frames / decay_frames)


def td_targets(
    ret: torch.Tensor,
    discount: torch.Tensor,
    q_next_online: torch.Tensor | None,
    q_next_target: torch.Tensor,
    double: bool,
) -> torch.Tensor:
    """y = R + discount * Q_target(s', a*) with a* = argmax Q_online(s') (double) or argmax Q_target(s').
    `discount` is gamma^n, or 0 for transitions whose episode ended (r alone for terminals)."""
    if double:
        assert q_next_online is not None
        a_star = q_next_online.argmax(dim=1, keepdim=True)
        nxt = q_next_target.gather(1, a_star).squeeze(1)
    else:
        nxt = q_next_target.max(dim=1).values
    return ret + discount * nxt


def margin_loss(q: torch.Tensor, a_expert: torch.Tensor, margin: float) -> torch.Tensor:
    """DQfD's large-margin supervised loss per sample [B]: J_E = max_a [Q(s, a) + margin * 1(a != a_E)] - Q(s, a_E).
    It is 0 exactly when Q(s, a_E) exceeds every other action's value by at least the margin."""
    q_e = q.gather(1, a_expert[:, None]).squeeze(1)
    bonus = torch.full_like(q, float(margin))
    bonus.scatter_(1, a_expert[:, None], 0.0)
    return (q + bonus).max(dim=1).values - q_e


def demo_count(batch_size: int, demo_fraction: float) -> int:
    """Demonstration samples in an RL minibatch: round(batch_size * demo_fraction), at least 1 when the fraction
    is positive and at most batch_size - 1 (the rest come from the agent's own replay)."""
    if demo_fraction <= 0:
        return 0
    return int(min(max(round(batch_size * demo_fraction), 1), batch_size - 1))


def mix_batches(demo: dict[str, np.ndarray], own: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """One minibatch: the demonstration samples first, then the replay samples; `is_demo` marks the former."""
    out = {k: np.concatenate([demo[k], own[k]]) for k in demo}
    out["is_demo"] = np.concatenate([np.ones(len(demo["action"]), np.bool_), np.zeros(len(own["action"]), np.bool_)])
    return out


def resolve_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise ValueError("device 'cuda' requested but torch sees no CUDA device; use --device cpu or auto")
    return torch.device(name)


def env_kwargs(cfg: DQNConfig, train: bool, seed: int = 0) -> tuple[str, dict[str, Any]]:
    """(env id, kwargs) of the training (shaped) or evaluation (sparse reward) envs of a config."""
    sensors = tuple(cfg.sensors)
    if train and cfg.demo_expert and cfg.demo_expert not in sensors:
        sensors = sensors + (cfg.demo_expert,)  # the expert acts from its sensor even if the network does not read it
    kw: dict[str, Any] = {"sensors": sensors, "max_steps": int(cfg.max_steps)}
    kw.update(cfg.env_kwargs)
    if cfg.scenario == "generated":
        kw.update(plan=None, regenerate_each_episode=True, generator=dict(cfg.generator, seed=int(seed)))
    else:
        kw["plan"] = cfg.scenario
    if train:
        kw["fire_coverage"] = tuple(cfg.coverage)
        kw.update(cfg.train_shaping)
    # scenario 'wildfire' / 'wildfire:SEED' / 'wildfire:PATH' is a terrain (issue 17), any other a building
    wildfire = str(cfg.scenario).split(":", 1)[0] == "wildfire"
    return ("firenav/Wildfire-v0" if wildfire else "firenav/Building-v0"), kw


def stored_specs(cfg: DQNConfig, obs_space) -> dict[str, tuple[tuple[int, ...], str]]:
    """How replay stores each entry: backbone features (float16) for the paper net, int8 for local_map."""
    specs = {}
    for k in cfg.sensors:
        sp = obs_space[k]
        if k == cfg.frame_key and cfg.network == "paper":
            specs[k] = ((FEATURE_DIM,), "float16")
        elif sp.dtype == np.uint8:
            specs[k] = (tuple(sp.shape), "uint8")
        elif k in ("local_map", "seen_fire"):  # values in [-1, 1]: int8 keeps replay small
            specs[k] = (tuple(sp.shape), "int8")
        else:
            specs[k] = (tuple(sp.shape), "float32")
    return specs


class Policy(torch.nn.Module):
    """Frame encoder (frozen backbone or identity) + Q-network + stacker: maps raw vector-env observations to
    Q-values, applying the same storage codec as replay so acting and learning see identical inputs."""

    def __init__(
        self, arch: dict[str, Any], specs: dict[str, tuple[tuple[int, ...], str]], device: torch.device
    ) -> None:
        super().__init__()
        self.arch = arch
        self.specs = specs
        self.device = device
        self.frame_key = arch["frame_key"]
        self.qnet = build_qnet(arch).to(device)
        self.backbone: VGGBackbone | None = None
        if arch["network"] == "paper":
            res = int(arch["obs_shapes"][self.frame_key][-1])
            self.backbone = VGGBackbone(res).to(device).eval()
            for p in self.backbone.parameters():
                p.requires_grad_(False)
        self.stacker = FrameStacker(int(arch["frame_stack"]))

    @torch.no_grad()
    def encode(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Per-entry stored (encoded) form of a batch of observations."""
        out = {}
        for k, (_, codec) in self.specs.items():
            x = obs[k]
            if k == self.frame_key and self.backbone is not None:
                t = torch.as_tensor(np.ascontiguousarray(x), device=self.device)
                feats = []
                for i in range(0, t.shape[0], 64):
                    feats.append(self.backbone(t[i : i + 64]).cpu())
                x = torch.cat(feats).numpy()
            out[k] = _encode(x, codec)
        return out

    def to_batch(self, d: dict[str, np.ndarray], prefix: str = "") -> dict[str, torch.Tensor]:
        b = {"frames": torch.as_tensor(d[prefix + "frames"], device=self.device)}
        for k in self.specs:
            if k != self.frame_key:
                b[k] = torch.as_tensor(d[prefix + k], device=self.device)
        return b

    @torch.no_grad()
    def observe(self, enc: dict[str, np.ndarray], first: np.ndarray) -> dict[str, np.ndarray]:
        """The decoded, stacked state of the newest encoded observations (first: episode starts)."""
        state = {}
        for k, (_, codec) in self.specs.items():
            dec = _decode(enc[k], codec)
            if k == self.frame_key:
                state["frames"] = self.stacker.push(dec, first)
            else:
                state[k] = dec
        return state

    @torch.no_grad()
    def q_values(self, state: dict[str, np.ndarray]) -> np.ndarray:
        return self.qnet(self.to_batch(state)).float().cpu().numpy()


def load_backbone(policy: Policy, path: str) -> None:
    """Load backbone weights (from `firenav backbone train`) into the policy's frozen backbone."""
    from firenav.agents.dqn.checkpoint import load_state_into

    tensors, _ = load_checkpoint(path)
    assert policy.backbone is not None
    load_state_into(policy.backbone, tensors, "backbone.", path)


def default_backbone_path() -> str:
    return os.path.join(os.path.dirname(os.path.dirname(__file__)), "models", "backbone.safetensors")


# --- evaluation ---------------------------------------------------------------------------------------
def eval_plan(cfg: DQNConfig) -> tuple[list[int], list[float]]:
    """The fixed evaluation episodes: seeds EVAL_SEED_BASE + i, coverages spread evenly over eval_coverages."""
    n = int(cfg.eval_episodes)
    covs = [cfg.eval_coverages[i % len(cfg.eval_coverages)] for i in range(n)]
    return [EVAL_SEED_BASE + i for i in range(n)], covs


@torch.no_grad()
def evaluate(
    policy: Policy,
    cfg: DQNConfig,
    seeds: list[int],
    coverages: list[float],
    epsilon: float | None = None,
    plan_seed: int = EVAL_SEED_BASE,
) -> dict[str, Any]:
    """Run one episode per (seed, coverage) with the paper's sparse reward; success, return, length."""
    env_id, kw = env_kwargs(cfg, train=False, seed=plan_seed)
    n = len(seeds)
    env = firenav.make_vec(env_id, n, fire_coverage=0.5, **kw)
    obs, _ = env.reset(seed=list(seeds), options=[{"coverage": float(c)} for c in coverages])
    eps = cfg.eval_epsilon if epsilon is None else float(epsilon)
    rng = np.random.default_rng(plan_seed)
    saved = policy.stacker.buf
    policy.stacker.buf = None
    done = np.zeros(n, np.bool_)
    outcome = np.empty(n, dtype=object)
    ret = np.zeros(n)
    length = np.zeros(n, np.int64)
    first = np.ones(n, np.bool_)
    while not done.all():
        state = policy.observe(policy.encode(obs), first)
        first[:] = False
        a = policy.q_values(state).argmax(1)
        rand = rng.random(n) < eps
        a = np.where(rand, rng.integers(0, 5, n), a).astype(np.int64)
        obs, r, term, trunc, info = env.step(a)
        ret += np.where(done, 0.0, r)
        new = (term | trunc) & ~done
        for i in np.flatnonzero(new):
            outcome[i] = info["outcome"][i]
            length[i] = info["steps"][i]
        done |= term | trunc
    policy.stacker.buf = saved
    succ = np.array([o == "success" for o in outcome])
    by_cov = {}
    for c in sorted(set(coverages)):
        m = np.array(coverages) == c
        by_cov[f"{c:g}"] = float(succ[m].mean())
    return {
        "success": float(succ.mean()),
        "return": float(ret.mean()),
        "length": float(length.mean()),
        "success_by_coverage": by_cov,
        "outcomes": {str(k): int((outcome == k).sum()) for k in set(outcome)},
    }


# --- the trainer ---------------------------------------------------------------------------------------
class Trainer:
    """One training run in `out_dir`; `run()` trains to cfg.total_frames (resumable)."""

    def __init__(self, cfg: DQNConfig, out_dir: str, resume: bool = False, progress: bool = True) -> None:
        self.cfg = cfg
        self.out = out_dir
        self.progress = progress
        import sys

        prog = "firenav" if sys.argv[0].endswith(("cli.py", "firenav")) else sys.argv[0]
        self.command = " ".join([prog] + sys.argv[1:])
        os.makedirs(os.path.join(out_dir, "checkpoints"), exist_ok=True)
        self.device = resolve_device(cfg.device)
        if self.device.type == "cpu":
            torch.set_num_threads(int(cfg.threads))
        torch.manual_seed(cfg.seed)
        self.rng = np.random.default_rng(cfg.seed)
        env_id, kw = env_kwargs(cfg, train=True, seed=cfg.seed)
        self.env = firenav.make_vec(env_id, cfg.num_envs, autoreset_mode="SameStep", **kw)
        space = self.env.single_observation_space
        self.obs_shapes = {k: tuple(space[k].shape) for k in cfg.sensors}
        self.specs = stored_specs(cfg, space)
        self.arch = architecture(cfg, self.obs_shapes)
        self.policy = Policy(self.arch, self.specs, self.device)
        if self.policy.backbone is not None:
            bpath = cfg.backbone_path or default_backbone_path()
            if os.path.exists(bpath):
                load_backbone(self.policy, bpath)
                self.backbone_source = bpath
            else:
                warnings.warn(
                    f"backbone weights {bpath} not found: the frozen backbone stays randomly initialised "
                    f"(train one with `firenav backbone train`)",
                    stacklevel=2,
                )
                self.backbone_source = "random"
        else:
            self.backbone_source = ""
        self.qnet = self.policy.qnet
        self.target = build_qnet(self.arch).to(self.device) if cfg.target_update_frames > 0 else None
        if self.target is not None:
            self.target.load_state_dict(self.qnet.state_dict())
            for p in self.target.parameters():
                p.requires_grad_(False)
        if cfg.optimizer == "adam":
            self.opt = torch.optim.Adam(self.qnet.parameters(), lr=cfg.lr, eps=1e-5, foreach=True)
        else:
            self.opt = torch.optim.RMSprop(self.qnet.parameters(), lr=cfg.lr, foreach=True)
        self.replay = ReplayMemory(
            cfg.buffer_frames, cfg.num_envs, self.specs, cfg.frame_key, cfg.frame_stack, cfg.n_step, cfg.gamma
        )
        self.demo: ReplayMemory | None = None
        self.demo_stats: dict[str, Any] = {}
        if cfg.demo_datasets:  # recorded demonstrations replace the expert's collection (firenav/demos)
            from firenav.demos.dataset import demo_memory

            self.demo, self.demo_stats = demo_memory(cfg.demo_datasets, cfg, space, self.specs, self.policy.encode)
        elif cfg.demo_expert:
            self.demo = ReplayMemory(
                cfg.demo_frames, cfg.num_envs, self.specs, cfg.frame_key, cfg.frame_stack, cfg.n_step, cfg.gamma
            )
        self.pretrained = 0
        self.margins: list[float] = []
        self.agree: list[float] = []
        self.frames = 0
        self.updates = 0
        self.episodes = 0
        self.wall = 0.0
        self.best = -1.0
        self.ep_ret = np.zeros(cfg.num_envs)
        self.recent: list[tuple[float, float, int]] = []  # (return, success, length) of recent episodes
        self.losses: list[float] = []
        self.qs: list[float] = []
        self.last_eval: dict[str, Any] | None = None
        if resume:
            self._restore()
            self._write_json("config.json", json.loads(cfg.to_json()))  # e.g. a new total_frames from --frames
        else:
            if os.path.exists(os.path.join(out_dir, "state")):
                raise FileExistsError(f"{out_dir} already holds a run; use --resume {out_dir} or another --out")
            self._write_json("config.json", json.loads(cfg.to_json()))
            obs, _ = self.env.reset(seed=[cfg.seed * 1000 + i for i in range(cfg.num_envs)])
            self.first = np.ones(cfg.num_envs, np.bool_)
            self.enc = self.policy.encode(obs)
            with open(os.path.join(out_dir, "metrics.csv"), "w", newline="") as f:
                csv.writer(f).writerow(METRICS)
            if self.demo is not None:
                if not cfg.demo_datasets:
                    self._collect_demos(obs)
                self.save_state()

    # --- demonstrations -------------------------------------------------------------------------------
    def _collect_demos(self, obs: dict[str, np.ndarray]) -> None:
        """Fill the demonstration memory with expert play in the training envs (which then go on with RL)."""
        from firenav.agents.expert import expert_actions

        cfg, N, demo = self.cfg, self.cfg.num_envs, self.demo
        assert demo is not None
        bar = None
        if self.progress:
            from tqdm import tqdm

            bar = tqdm(total=demo.T * N, unit="frame", desc="demonstrations", dynamic_ncols=True)
        t0 = time.perf_counter()
        ep_ret = np.zeros(N)
        rets, succ, lens = [], [], []
        for _ in range(demo.T):
            actions = expert_actions(obs[cfg.demo_expert])
            obs, reward, term, trunc, info = self.env.step(actions)
            ended = term | trunc
            demo.add(self.enc, actions, reward, term, ended, self.first)
            ep_ret += reward
            for i in np.flatnonzero(ended):
                fi = info["final_info"]
                rets.append(float(ep_ret[i]))
                succ.append(float(fi["outcome"][i] == "success"))
                lens.append(int(fi["steps"][i]))
                ep_ret[i] = 0.0
            self.first = ended.copy()
            self.enc = self.policy.encode(obs)
            if bar is not None:
                bar.update(N)
        if bar is not None:
            bar.close()
        self.ep_ret = ep_ret  # the envs' running episodes continue under RL
        self.demo_stats = {
            "frames": demo.frames,
            "episodes": len(succ),
            "success": float(np.mean(succ)) if succ else 0.0,
            "return": float(np.mean(rets)) if rets else 0.0,
            "length": float(np.mean(lens)) if lens else 0.0,
            "wall_s": round(time.perf_counter() - t0, 2),
        }
        self.wall += time.perf_counter() - t0

    def _pretrain(self) -> None:
        """pretrain_updates updates on demonstration minibatches only (resumable), then an evaluation."""
        cfg = self.cfg
        if self.demo is None or self.pretrained >= cfg.pretrain_updates:
            return
        bar = None
        if self.progress:
            from tqdm import tqdm

            bar = tqdm(
                total=cfg.pretrain_updates,
                initial=self.pretrained,
                unit="update",
                desc="pretraining",
                dynamic_ncols=True,
            )
        t0 = time.perf_counter()
        wall0 = self.wall
        sync = max(1, cfg.target_update_frames // cfg.train_every)
        while self.pretrained < cfg.pretrain_updates:
            self._update(demo_only=True)
            self.pretrained += 1
            if self.target is not None and self.pretrained % sync == 0:
                self.target.load_state_dict(self.qnet.state_dict())
            self.wall = wall0 + time.perf_counter() - t0
            if bar is not None:
                bar.update(1)
                if self.pretrained % 100 == 0:
                    bar.set_postfix(
                        margin=f"{np.mean(self.margins[-100:]):.3f}",
                        acc=f"{np.mean(self.agree[-100:]):.3f}",
                        refresh=False,
                    )
            if self.pretrained >= cfg.pretrain_updates:
                if self.target is not None:
                    self.target.load_state_dict(self.qnet.state_dict())
                self._evaluate()
                # the pretrained-only model, to compare with the final one on the same episodes
                self.save_model(os.path.join(self.out, "checkpoints", "pretrained.safetensors"), self.last_eval)
                self._log(epsilon_at(0, cfg.eps_start, cfg.eps_end, cfg.eps_frames), 0.0)
                self.save_state()
            elif self.pretrained % PRETRAIN_SNAPSHOT_EVERY == 0:
                self.save_state()
        if bar is not None:
            bar.close()

    # --- the loop -------------------------------------------------------------------------------------
    def run(self, stop_at: int | None = None, snapshot: bool = True) -> dict[str, Any]:
        """Train until cfg.total_frames (or `stop_at` frames, for tests and chunked callers); returns the last
        metrics row. `snapshot=False` skips the closing snapshot and plot (callers that stop often)."""
        cfg = self.cfg
        end = cfg.total_frames if stop_at is None else min(stop_at, cfg.total_frames)
        N = cfg.num_envs
        self._pretrain()
        bar = None
        if self.progress:
            from tqdm import tqdm

            bar = tqdm(total=cfg.total_frames, initial=self.frames, unit="frame", dynamic_ncols=True, smoothing=0.05)
        t0 = time.perf_counter()
        wall0 = self.wall
        frames0 = self.frames
        row: dict[str, Any] = {}
        while self.frames < end:
            # 1) act epsilon-greedily from the stacked state
            eps = epsilon_at(self.frames, cfg.eps_start, cfg.eps_end, cfg.eps_frames)
            self._pin_threads()
            state = self.policy.observe(self.enc, self.first)
            greedy = self.policy.q_values(state).argmax(1)
            rand = self.rng.random(N) < eps
            actions = np.where(rand, self.rng.integers(0, 5, N), greedy).astype(np.int64)
            # 2) step all envs; SAME_STEP autoreset: obs already holds the next episode's first observation
            obs, reward, term, trunc, info = self.env.step(actions)
            ended = term | trunc
            self.replay.add(self.enc, actions, reward, term, ended, self.first)
            self.ep_ret += reward
            for i in np.flatnonzero(ended):
                fi = info["final_info"]
                self.recent.append((float(self.ep_ret[i]), float(fi["outcome"][i] == "success"), int(fi["steps"][i])))
                self.ep_ret[i] = 0.0
                self.episodes += 1
            self.recent = self.recent[-200:]
            self.first = ended.copy()
            self.enc = self.policy.encode(obs)
            self.frames += N
            # 3) learn: keep updates at (frames - learning_starts) / train_every * updates_per_train
            if self.frames >= cfg.learning_starts and self.replay.valid_range()[1] > self.replay.valid_range()[0]:
                due = (self.frames - cfg.learning_starts) // cfg.train_every * cfg.updates_per_train + 1
                while self.updates < due:
                    self._update()
                    self.updates += 1
                    if (
                        self.target is not None
                        and self.updates % max(1, cfg.target_update_frames // cfg.train_every) == 0
                    ):
                        self.target.load_state_dict(self.qnet.state_dict())
            self.wall = wall0 + time.perf_counter() - t0
            # 4) bookkeeping on frame multiples (aligned so a resumed run does them at the same frames)
            crossed = lambda every: every > 0 and (self.frames // every) != ((self.frames - N) // every)  # noqa: E731
            if crossed(cfg.eval_every) or self.frames >= cfg.total_frames:
                self._evaluate()
            if crossed(cfg.log_every) or self.frames >= cfg.total_frames or self.last_eval is not None:
                fps = (self.frames - frames0) / max(self.wall - wall0, 1e-9)
                row = self._log(eps, fps)
            if bar is not None:
                bar.update(N)
                if self.frames % (N * 20) == 0:
                    rec = self.recent[-100:]
                    bar.set_postfix(
                        fps=f"{(self.frames - frames0) / max(self.wall - wall0, 1e-9):.0f}",
                        eps=f"{eps:.2f}",
                        ret=f"{np.mean([r[0] for r in rec]) if rec else 0:.2f}",
                        succ=f"{np.mean([r[1] for r in rec]) if rec else 0:.2f}",
                        refresh=False,
                    )
            if crossed(cfg.save_every):
                self.save_state()
        if bar is not None:
            bar.close()
        if snapshot:
            self.save_state()
            self.plot()
        return row

    def _batch(self, demo_only: bool) -> tuple[dict[str, np.ndarray], int]:
        """A minibatch and how many of its (leading) samples are demonstrations."""
        cfg = self.cfg
        if self.demo is None:
            return self.replay.sample(cfg.batch_size, self.rng), 0
        if demo_only:
            return self.demo.sample(cfg.batch_size, self.rng), cfg.batch_size
        n_demo = demo_count(cfg.batch_size, cfg.demo_fraction)
        if n_demo == 0:
            return self.replay.sample(cfg.batch_size, self.rng), 0
        d = self.demo.sample(n_demo, self.rng)
        own = self.replay.sample(cfg.batch_size - n_demo, self.rng)
        return mix_batches(d, own), n_demo

    def _pin_threads(self) -> None:
        """Keep torch at cfg.threads: numba's first parallel env step re-initialises the shared OpenMP runtime
        and resets torch's intra-op threads to the core count (measured: 2 threads on the busy 2-core machine
        made an update 25x slower)."""
        if self.device.type == "cpu" and torch.get_num_threads() != int(self.cfg.threads):
            torch.set_num_threads(int(self.cfg.threads))

    def _update(self, demo_only: bool = False) -> None:
        cfg = self.cfg
        self._pin_threads()
        b, n_demo = self._batch(demo_only)
        s = self.policy.to_batch(b)
        s2 = self.policy.to_batch(b, "next_")
        a = torch.as_tensor(b["action"], device=self.device)
        ret = torch.as_tensor(b["return"], device=self.device)
        disc = torch.as_tensor(b["discount"], device=self.device)
        with torch.no_grad():
            tnet = self.target if self.target is not None else self.qnet
            q_next_t = tnet(s2)
            q_next_o = self.qnet(s2) if (cfg.double_dqn and self.target is not None) else q_next_t
            y = td_targets(ret, disc, q_next_o, q_next_t, cfg.double_dqn)
        q_all = self.qnet(s)
        q = q_all.gather(1, a[:, None]).squeeze(1)
        loss = F.smooth_l1_loss(q, y) if cfg.loss == "huber" else F.mse_loss(q, y)
        if n_demo > 0:
            je = margin_loss(q_all[:n_demo], a[:n_demo], cfg.margin).mean()
            if cfg.margin_coef > 0:
                loss = loss + cfg.margin_coef * je
            self.margins.append(float(je.detach()))
            self.agree.append(float((q_all[:n_demo].detach().argmax(1) == a[:n_demo]).float().mean()))
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        if cfg.grad_clip > 0:
            torch.nn.utils.clip_grad_norm_(self.qnet.parameters(), cfg.grad_clip)
        self.opt.step()
        self.losses.append(float(loss.detach()))
        self.qs.append(float(q.detach().mean()))
        if len(self.losses) > 1000:
            self.losses = self.losses[-500:]
            self.qs = self.qs[-500:]
        if len(self.margins) > 1000:
            self.margins = self.margins[-500:]
            self.agree = self.agree[-500:]

    # --- evaluation, logging, checkpoints -------------------------------------------------------------
    def _evaluate(self) -> None:
        seeds, covs = eval_plan(self.cfg)
        res = evaluate(self.policy, self.cfg, seeds, covs)
        self.last_eval = res
        if res["success"] > self.best:
            self.best = res["success"]
            self.save_model(os.path.join(self.out, "checkpoints", "best.safetensors"), res)
        self.save_model(os.path.join(self.out, "checkpoints", "last.safetensors"), res)

    def _log(self, eps: float, fps: float) -> dict[str, Any]:
        rec = self.recent[-100:]
        ev = self.last_eval
        row = {
            "frames": self.frames,
            "updates": self.updates,
            "episodes": self.episodes,
            "wall_s": round(self.wall, 2),
            "fps": round(fps, 1),
            "epsilon": round(eps, 4),
            "loss": round(float(np.mean(self.losses[-100:])), 5) if self.losses else "",
            "q_mean": round(float(np.mean(self.qs[-100:])), 4) if self.qs else "",
            "train_return": round(float(np.mean([r[0] for r in rec])), 4) if rec else "",
            "train_success": round(float(np.mean([r[1] for r in rec])), 4) if rec else "",
            "train_length": round(float(np.mean([r[2] for r in rec])), 1) if rec else "",
            "eval_success": round(ev["success"], 4) if ev else "",
            "eval_return": round(ev["return"], 4) if ev else "",
            "eval_length": round(ev["length"], 1) if ev else "",
            "best_eval_success": round(max(self.best, 0.0), 4),
            "margin_loss": round(float(np.mean(self.margins[-100:])), 5) if self.margins else "",
            "demo_accuracy": round(float(np.mean(self.agree[-100:])), 4) if self.agree else "",
            "pretrain_updates": self.pretrained,
        }
        self.last_eval = None
        with open(os.path.join(self.out, "metrics.csv"), "a", newline="") as f:
            csv.writer(f).writerow([row[k] for k in METRICS])
        self._tensorboard(row)
        return row

    def _tensorboard(self, row: dict[str, Any]) -> None:
        """The same row to TensorBoard (DIR/tb) when torch.utils.tensorboard imports; nothing otherwise."""
        if getattr(self, "_tb", None) is None:
            try:
                from torch.utils.tensorboard import SummaryWriter

                self._tb = SummaryWriter(os.path.join(self.out, "tb"))
            except ImportError:  # tensorboard is optional
                self._tb = False
        if self._tb:
            for k, v in row.items():
                if k != "frames" and v not in ("", None):
                    self._tb.add_scalar(k, float(v), int(row["frames"]))
            self._tb.flush()

    def model_meta(self, eval_result: dict[str, Any] | None = None) -> dict[str, Any]:
        _, kw = env_kwargs(self.cfg, train=False)
        agent_kw = {k: v for k, v in kw.items() if k not in ("sensors", "plan", "generator", "regenerate_each_episode")}
        return {
            "config": json.loads(self.cfg.to_json()),
            "architecture": self.arch,
            "architecture_hash": architecture_hash(self.arch),
            "sensors": list(self.cfg.sensors),
            "obs_shapes": {k: list(v) for k, v in self.obs_shapes.items()},
            "env_kwargs": agent_kw,
            "specs": {k: [list(s), c] for k, (s, c) in self.specs.items()},
            "frames": self.frames,
            "updates": self.updates,
            "eval": eval_result,
            "backbone_source": self.backbone_source,
            "pretrain_updates": self.pretrained,
            "demonstrations": self.demo_stats or None,
            "tier": sensor_tier(self.cfg.sensors),
            "rl_updates": self.updates,
            "rl_frames": self.frames,
            "wall_s": round(self.wall, 1),
            "command": self.command,
        }

    def model_tensors(self) -> dict[str, torch.Tensor]:
        t = {f"qnet.{k}": v for k, v in self.qnet.state_dict().items()}
        if self.policy.backbone is not None:
            t.update({f"backbone.{k}": v for k, v in self.policy.backbone.state_dict().items()})
        return t

    def save_model(self, path: str, eval_result: dict[str, Any] | None = None) -> None:
        save_checkpoint(path, self.model_tensors(), self.model_meta(eval_result))

    def _write_json(self, name: str, obj: Any, base: str | None = None) -> None:
        path = os.path.join(base or self.out, name)
        tmp = path + ".tmp"
        with open(tmp, "w", encoding="utf-8") as f:
            json.dump(obj, f, indent=2, sort_keys=True)
        os.replace(tmp, path)

    def save_state(self) -> None:
        """A resumable snapshot in DIR/state, swapped in atomically (state.tmp -> state)."""
        from safetensors.torch import save_file

        final = os.path.join(self.out, "state")
        tmp = final + ".tmp"
        shutil.rmtree(tmp, ignore_errors=True)
        os.makedirs(tmp)
        tensors = self.model_tensors()
        if self.target is not None:
            tensors.update({f"target.{k}": v for k, v in self.target.state_dict().items()})
        opt = self.opt.state_dict()
        for i, st in opt["state"].items():
            for k, v in st.items():
                tensors[f"opt.{i}.{k}"] = v if torch.is_tensor(v) else torch.tensor(v)
        tensors["torch_rng"] = torch.get_rng_state()
        save_file(
            {k: v.detach().cpu().contiguous() for k, v in tensors.items()}, os.path.join(tmp, "weights.safetensors")
        )
        self.replay.save(os.path.join(tmp, "replay.npz"))
        if self.demo is not None:
            self.demo.save(os.path.join(tmp, "demo.npz"))
        core = self.env.core
        arrays = {f"core__{k}": v for k, v in vars(core).items() if isinstance(v, np.ndarray)}
        stk = self.policy.stacker.buf
        arrays.update(first=self.first, ep_ret=self.ep_ret, **{f"enc__{k}": v for k, v in self.enc.items()})
        if stk is not None:
            arrays["stacker"] = stk
        np.savez(os.path.join(tmp, "env.npz"), **arrays)
        state = {
            "frames": self.frames,
            "updates": self.updates,
            "episodes": self.episodes,
            "wall": self.wall,
            "best": self.best,
            "recent": self.recent,
            "losses": self.losses[-100:],
            "qs": self.qs[-100:],
            "rng": _rng_state(self.rng),
            "env_rngs": self.env.rng_states(),
            "env_needs_reset": self.env._needs_reset.tolist(),
            "opt_param_groups": opt["param_groups"],
            "opt_state_keys": {str(i): sorted(st) for i, st in opt["state"].items()},
            "opt_scalar_keys": {
                str(i): sorted(k for k, v in st.items() if not torch.is_tensor(v)) for i, st in opt["state"].items()
            },
            "config": json.loads(self.cfg.to_json()),
            "architecture_hash": architecture_hash(self.arch),
            "pretrained": self.pretrained,
            "demo_stats": self.demo_stats,
            "margins": self.margins[-100:],
            "agree": self.agree[-100:],
        }
        self._write_json("state.json", state, tmp)
        old = final + ".old"
        shutil.rmtree(old, ignore_errors=True)
        if os.path.exists(final):
            os.replace(final, old)
        os.replace(tmp, final)
        shutil.rmtree(old, ignore_errors=True)

    def _restore(self) -> None:
        from safetensors.torch import load_file

        from firenav.agents.dqn.checkpoint import load_state_into

        d = os.path.join(self.out, "state")
        if not os.path.isdir(d) and os.path.isdir(d + ".old"):
            d = d + ".old"  # interrupted between the two renames of save_state
        if not os.path.isdir(d):
            raise CheckpointError(f"--resume {self.out}: no resumable snapshot (missing {d})")
        try:
            with open(os.path.join(d, "state.json"), encoding="utf-8") as f:
                st = json.load(f)
            tensors = load_file(os.path.join(d, "weights.safetensors"))
        except (OSError, ValueError) as exc:
            raise CheckpointError(f"--resume {self.out}: snapshot is missing or truncated ({exc})") from None
        if st["architecture_hash"] != architecture_hash(self.arch):
            raise CheckpointError(f"--resume {self.out}: the snapshot's architecture does not match its config.json")
        load_state_into(self.qnet, tensors, "qnet.", d)
        if self.policy.backbone is not None:
            load_state_into(self.policy.backbone, tensors, "backbone.", d)
        if self.target is not None:
            load_state_into(self.target, tensors, "target.", d)
        opt_state: dict[int, dict[str, Any]] = {}
        for i, keys in st["opt_state_keys"].items():
            scal = set(st["opt_scalar_keys"][i])
            opt_state[int(i)] = {
                k: (tensors[f"opt.{i}.{k}"].item() if k in scal else tensors[f"opt.{i}.{k}"]) for k in keys
            }
        self.opt.load_state_dict({"state": opt_state, "param_groups": st["opt_param_groups"]})
        torch.set_rng_state(tensors["torch_rng"])
        self.replay.load(os.path.join(d, "replay.npz"))
        if self.demo is not None:
            dpath = os.path.join(d, "demo.npz")
            if not os.path.exists(dpath):
                raise CheckpointError(f"--resume {self.out}: the snapshot has no demonstration memory ({dpath})")
            self.demo.load(dpath)
        with np.load(os.path.join(d, "env.npz"), allow_pickle=False) as z:
            core = self.env.core
            for k in z.files:
                if k.startswith("core__"):
                    getattr(core, k[6:])[...] = z[k]
            self.first = z["first"].copy()
            self.ep_ret = z["ep_ret"].copy()
            self.enc = {k[5:]: z[k].copy() for k in z.files if k.startswith("enc__")}
            self.policy.stacker.buf = z["stacker"].copy() if "stacker" in z.files else None
        self.env.set_rng_states(st["env_rngs"])
        self.env._needs_reset[:] = st["env_needs_reset"]
        self.env._was_reset = True
        self.rng.bit_generator.state = st["rng"]
        self.frames, self.updates, self.episodes = int(st["frames"]), int(st["updates"]), int(st["episodes"])
        self.wall, self.best = float(st["wall"]), float(st["best"])
        self.recent = [tuple(x) for x in st["recent"]]
        self.losses, self.qs = list(st["losses"]), list(st["qs"])
        self.pretrained = int(st.get("pretrained", 0))
        self.demo_stats = dict(st.get("demo_stats") or {})
        self.margins, self.agree = list(st.get("margins", [])), list(st.get("agree", []))
        # drop metrics rows logged after the snapshot
        mpath = os.path.join(self.out, "metrics.csv")
        if os.path.exists(mpath):
            with open(mpath, newline="") as f:
                rows = list(csv.reader(f))
            keep = [rows[0]] + [r for r in rows[1:] if r and int(r[0]) <= self.frames]
            tmp = mpath + ".tmp"
            with open(tmp, "w", newline="") as f:
                csv.writer(f).writerows(keep)
            os.replace(tmp, mpath)

    def plot(self) -> None:
        """learning_curve.png from metrics.csv (train and eval success, return), written atomically."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        with open(os.path.join(self.out, "metrics.csv"), newline="") as f:
            rows = list(csv.DictReader(f))
        if not rows:
            return
        fig, ax = plt.subplots(1, 2, figsize=(10, 3.6))

        def series(key: str) -> tuple[list[float], list[float]]:
            pts = [(float(r["frames"]), float(r[key])) for r in rows if r.get(key) not in ("", None)]
            return [p[0] for p in pts], [p[1] for p in pts]

        for key, lab in (("train_success", "train (shaped, epsilon)"), ("eval_success", "eval (fixed seeds)")):
            x, y = series(key)
            ax[0].plot(x, y, label=lab, marker="o" if key.startswith("eval") else None)
        ax[0].set_xlabel("frames")
        ax[0].set_ylabel("success rate")
        ax[0].set_ylim(0, 1)
        ax[0].legend()
        for key in ("train_return", "eval_return"):
            x, y = series(key)
            ax[1].plot(x, y, label=key, marker="o" if key.startswith("eval") else None)
        ax[1].set_xlabel("frames")
        ax[1].set_ylabel("episode return")
        ax[1].legend()
        fig.suptitle(f"DQN ({self.cfg.name}) on {self.cfg.scenario}")
        fig.tight_layout()
        tmp = os.path.join(self.out, "learning_curve.tmp.png")
        fig.savefig(tmp, dpi=90)
        plt.close(fig)
        os.replace(tmp, os.path.join(self.out, "learning_curve.png"))


def _rng_state(rng: np.random.Generator) -> dict[str, Any]:
    return rng.bit_generator.state


def load_run_config(out_dir: str) -> DQNConfig:
    path = os.path.join(out_dir, "config.json")
    if not os.path.exists(path):
        raise CheckpointError(f"--resume {out_dir}: no config.json (not a training run directory)")
    with open(path, encoding="utf-8") as f:
        return DQNConfig.from_dict(json.load(f))


def train(cfg: DQNConfig, out_dir: str, progress: bool = True) -> dict[str, Any]:
    """A new run: train `cfg` into `out_dir`."""
    return Trainer(cfg, out_dir, resume=False, progress=progress).run()


def resume(out_dir: str, total_frames: int | None = None, progress: bool = True) -> dict[str, Any]:
    """Continue the run in `out_dir` where its last snapshot stopped (optionally to a new frame total)."""
    cfg = load_run_config(out_dir)
    if total_frames is not None:
        cfg = cfg.replace(total_frames=int(total_frames))
    return Trainer(cfg, out_dir, resume=True, progress=progress).run()


__all__ = [
    "METRICS",
    "Policy",
    "Trainer",
    "demo_count",
    "epsilon_at",
    "evaluate",
    "margin_loss",
    "mix_batches",
    "resume",
    "td_targets",
    "train",
    "math",
]
