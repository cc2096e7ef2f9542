"""DQN and DQfD over the native vector env, top to bottom in one place (CleanRL's dqn.py), with exact resume.

    collect: many envs through `firenav.make_vec` (SAME_STEP autoreset), epsilon-greedy on the online net
    store:   one single-frame slot per env step in `ReplayMemory` (backbone features for the paper net)
    learn:   every `train_every` frames a minibatch, n-step double-DQN TD targets from the target network,
             Huber or squared loss, gradient clipping, Adam or RMSProp
    track:   metrics.csv (+ TensorBoard), tqdm bar (frames/s, epsilon, return, success), periodic evaluation
             on the certified episodes the caller passes (or fixed raw seeds), best checkpoint, learning_curve.png
    demos:   with cfg.demo_expert (DQfD, Hester et al. 2018): before RL, demo_frames of expert play go into a
             separate demonstration memory that is never overwritten; pretrain_updates updates on it alone, then
             every RL minibatch draws demo_fraction of its samples from it; demonstration samples add the
             large-margin loss J_E = max_a[Q(s, a) + margin 1(a != a_E)] - Q(s, a_E), weighted margin_coef
    resume:  a snapshot in DIR/state (weights, optimizer, replay .npz, demo .npz, env arrays, RNG states as JSON)

Run directory: config.json, metrics.csv, tb/, checkpoints/{pretrained,best,last}.safetensors (+ .json),
learning_curve.png, eval_episodes.json, init.json (a fine-tuned run), state/ (resumable snapshot).

Phases of a run (each resumable from its snapshot): demonstration collection (new runs, in the constructor,
then a snapshot), pretraining on demonstrations (snapshots every PRETRAIN_SNAPSHOT_EVERY updates, an evaluation
at its end), RL to total_frames. `frames` counts RL frames only; demonstration frames are extra.

The shared parts are the training core's (`firenav.training`): replay storage (`replay`), DQfD memories from
datasets (`demonstrations`), evaluation (`evaluate`), the snapshot's state_dict encodings (`checkpoint`) and
metrics.csv / TensorBoard / the learning curve (`logger`); what an agent needs at play time (networks, the
inference policy, checkpoint files) stays in `firenav.agents.dqn`.

Why over 500 lines: one algorithm that reads top to bottom (collection, pretraining, the loop, the update,
snapshot and resume) is one file, as in CleanRL; its shared parts already live in the core.
"""

from __future__ import annotations

import json
import os
import sys
import time
import warnings
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

import firenav
from firenav.agents.dqn.checkpoint import CheckpointError, load_state_into, save_checkpoint
from firenav.agents.dqn.config import PRESET_DEVIATIONS, DQNConfig, sensor_tier
from firenav.agents.dqn.inference import (
    Policy,
    default_backbone_path,
    env_kwargs,
    load_backbone,
    resolve_device,
    stored_specs,
)
from firenav.agents.dqn.networks import architecture, architecture_hash, build_qnet
from firenav.io import atomic_dir, atomic_write_json, read_atomic_dir
from firenav.training.checkpoint import env_state_from_parts, env_state_parts, load_optimizer, optimizer_tensors
from firenav.training.demonstrations import collect_expert_demos, demo_memory
from firenav.training.evaluate import eval_plan, evaluate_dqn
from firenav.training.logger import EPISODE_METRICS, MetricsLogger, plot_learning_curve
from firenav.training.replay import ReplayBatch, ReplayMemory

METRICS = (
    "frames",
    "updates",
    "episodes",
    "wall_s",
    "fps",
    "epsilon",
    "loss",
    "q_mean",
    *EPISODE_METRICS,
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


# --- the trainer ---------------------------------------------------------------------------------------
@dataclass
class Counters:
    """A run's progress, saved in every snapshot (state.json) and restored on resume."""

    frames: int = 0
    """RL frames collected (demonstration frames are not counted)."""
    updates: int = 0
    """RL gradient updates."""
    episodes: int = 0
    """Training episodes finished under RL."""
    pretrained: int = 0
    """Pretraining updates done on demonstrations alone."""
    wall: float = 0.0
    """Training wall-clock seconds (demonstration collection, pretraining, RL and evaluations)."""
    best: float = -1.0
    """Best evaluation success so far (-1 before the first evaluation)."""


class Trainer:
    """One training run in `out_dir`; `run()` trains to cfg.total_frames (resumable)."""

    def __init__(
        self,
        cfg: DQNConfig,
        out_dir: str,
        resume: bool = False,
        progress: bool = True,
        episode_pool: list | None = None,
        init: str | None = None,
        eval_specs: list | None = None,
    ) -> None:
        """episode_pool: the certified training episodes when cfg.train_episodes is 'certified' (computed by the
        caller, `firenav.bench.certify.training_pool_for`, so the trainer needs nothing above its layer; a
        resumed run takes the pool from its snapshot).
        init: fine-tune, starting from this checkpoint (a shipped agent name such as 'dqn-camera', a
        .safetensors file or a run directory) instead of a random init; its network and input shapes must be
        this run's. Demonstrations (which do not depend on the weights) are collected first, then the weights are
        loaded into the online and target networks and the first snapshot is written, so --resume goes on from
        the fine-tuned weights. Recorded in DIR/init.json and in every saved model's metadata (`init`).
        eval_specs: the periodic evaluation's episodes, oracle-certified (computed by the caller,
        `firenav.bench.certify.certified_eval_for`, like episode_pool; kept in DIR/eval_episodes.json, which a
        resumed run reads). Without them (a generated building per episode has no fixed episodes to certify) the
        evaluation plays eval_plan's raw seeds; each evaluation records which (`eval.episodes`)."""
        self.cfg = cfg
        self.out = out_dir
        self.progress = progress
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
        if episode_pool:  # oracle-certified training episodes (firenav.bench.certify.training_pool_for)
            self.env.set_episode_pool(list(episode_pool))
        elif cfg.train_episodes == "certified" and not resume:
            raise ValueError(
                "train_episodes 'certified' needs its episode pool: pass episode_pool="
                "firenav.bench.certify.training_pool_for(cfg) (firenav train does)"
            )
        space = self.env.single_observation_space
        self.obs_shapes = {k: tuple(space[k].shape) for k in cfg.sensors}
        self.specs = stored_specs(cfg, space)
        self.arch = architecture(cfg, self.obs_shapes)
        self.policy = Policy(self.arch, self.specs, self.device)
        # a wrong --init checkpoint fails here, before minutes of demonstrations
        init_ckpt = self._check_init(init) if (init is not None and not resume) else None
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
            self.demo, self.demo_stats = demo_memory(cfg.demo_datasets, cfg, space, self.specs, self.policy.encode)
        elif cfg.demo_expert:
            self.demo = ReplayMemory(
                cfg.demo_frames, cfg.num_envs, self.specs, cfg.frame_key, cfg.frame_stack, cfg.n_step, cfg.gamma
            )
        self.count = Counters()
        self.margins: list[float] = []
        self.agree: list[float] = []
        self.ep_ret = np.zeros(cfg.num_envs)
        self.recent: list[tuple[float, float, int]] = []  # (return, success, length) of recent episodes
        self.losses: list[float] = []
        self.qs: list[float] = []
        self.last_eval: dict[str, Any] | None = None
        self.init: dict[str, Any] | None = None
        self.eval_specs = list(eval_specs or [])
        espath = os.path.join(out_dir, "eval_episodes.json")
        if resume and os.path.exists(espath):
            from firenav.fire.scenario import EpisodeSpec

            with open(espath, encoding="utf-8") as f:
                self.eval_specs = [
                    EpisodeSpec(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in d.items()})
                    for d in json.load(f)
                ]
        if resume:
            if init is not None:
                raise ValueError("init is for a new run; a resumed run goes on from its own snapshot")
            self._restore()
            # metrics rows logged after the snapshot go (the run logs them again)
            self.log = MetricsLogger(out_dir, METRICS, resume_frames=self.count.frames, float_format=None)
            ipath = os.path.join(out_dir, "init.json")
            if os.path.exists(ipath):
                with open(ipath, encoding="utf-8") as f:
                    self.init = json.load(f)
            self._write_json("config.json", json.loads(cfg.to_json()))  # e.g. a new total_frames from --frames
        else:
            if os.path.exists(os.path.join(out_dir, "state")):
                raise FileExistsError(f"{out_dir} already holds a run; use --resume {out_dir} or another --out")
            self._write_json("config.json", json.loads(cfg.to_json()))
            if self.eval_specs:
                self._write_json("eval_episodes.json", [asdict(sp) for sp in self.eval_specs])
            obs, _ = self.env.reset(seed=[cfg.seed * 1000 + i for i in range(cfg.num_envs)])
            self.first = np.ones(cfg.num_envs, np.bool_)
            self.enc = self.policy.encode(obs)
            self.log = MetricsLogger(out_dir, METRICS, float_format=None)
            if self.demo is not None:
                if not cfg.demo_datasets:
                    self._collect_demos(obs)
                if init_ckpt is None:
                    self.save_state()
            if init_ckpt is not None:
                self._init_from(init, *init_ckpt)
                self.save_state()

    def _check_init(self, name_or_path: str) -> tuple[str, dict[str, torch.Tensor], dict[str, Any]]:
        """(path, tensors, metadata) of the --init checkpoint; CheckpointError unless it is this run's network."""
        from firenav.agents.dqn.checkpoint import load_checkpoint
        from firenav.agents.dqn.policy import resolve_checkpoint

        path = resolve_checkpoint(name_or_path)
        tensors, meta = load_checkpoint(path)
        theirs = meta.get("architecture")
        if theirs != self.arch:
            diff = sorted(k for k in set(self.arch) | set(theirs or {}) if (theirs or {}).get(k) != self.arch.get(k))
            raise CheckpointError(
                f"--init {name_or_path}: {path} has another network or inputs than this run (differs in "
                f"{', '.join(diff) or 'everything'}); fine-tune it with its own preset and sensors "
                f"(it was made by: {meta.get('command', 'unknown')})"
            )
        return path, tensors, meta

    def _init_from(self, name_or_path: str, path: str, tensors: dict[str, torch.Tensor], meta: dict[str, Any]) -> None:
        """Load a checkpoint's Q-network (and backbone, if it has one) as the starting point (see __init__)."""
        load_state_into(self.qnet, tensors, "qnet.", path)
        if self.policy.backbone is not None and any(k.startswith("backbone.") for k in tensors):
            load_state_into(self.policy.backbone, tensors, "backbone.", path)
            self.policy._feature_cache.clear()
        if self.target is not None:
            self.target.load_state_dict(self.qnet.state_dict())
        self.init = {
            "init": name_or_path,
            "checkpoint": os.path.abspath(path),
            "frames": meta.get("rl_frames", meta.get("frames")),
            "pretrain_updates": meta.get("pretrain_updates"),
        }
        self._write_json("init.json", self.init)

    # read-only views of the counters, for callers and tests
    @property
    def frames(self) -> int:
        return self.count.frames

    @property
    def updates(self) -> int:
        return self.count.updates

    @property
    def episodes(self) -> int:
        return self.count.episodes

    @property
    def pretrained(self) -> int:
        return self.count.pretrained

    @property
    def best(self) -> float:
        return self.count.best

    # --- demonstrations -------------------------------------------------------------------------------
    def _collect_demos(self, obs: dict[str, np.ndarray]) -> None:
        """Fill the demonstration memory with expert play in the training envs (which then go on with RL)."""
        assert self.demo is not None
        t0 = time.perf_counter()
        self.enc, self.first, self.ep_ret, self.demo_stats = collect_expert_demos(
            self.env, self.demo, self.cfg.demo_expert, obs, self.enc, self.first, self.policy.encode, self.progress
        )
        self.count.wall += time.perf_counter() - t0

    def _pretrain(self) -> None:
        """pretrain_updates updates on demonstration minibatches only (resumable), then an evaluation."""
        cfg = self.cfg
        if self.demo is None or self.count.pretrained >= cfg.pretrain_updates:
            return
        bar = None
        if self.progress:
            from tqdm import tqdm

            bar = tqdm(
                total=cfg.pretrain_updates,
                initial=self.count.pretrained,
                unit="update",
                desc="pretraining",
                dynamic_ncols=True,
            )
        t0 = time.perf_counter()
        wall0 = self.count.wall
        sync = max(1, cfg.target_update_frames // cfg.train_every)
        while self.count.pretrained < cfg.pretrain_updates:
            self._update(demo_only=True)
            self.count.pretrained += 1
            if self.target is not None and self.count.pretrained % sync == 0:
                self.target.load_state_dict(self.qnet.state_dict())
            self.count.wall = wall0 + time.perf_counter() - t0
            if bar is not None:
                bar.update(1)
                if self.count.pretrained % 100 == 0:
                    bar.set_postfix(
                        margin=f"{np.mean(self.margins[-100:]):.3f}",
                        acc=f"{np.mean(self.agree[-100:]):.3f}",
                        refresh=False,
                    )
            if self.count.pretrained >= cfg.pretrain_updates:
                if self.target is not None:
                    self.target.load_state_dict(self.qnet.state_dict())
                self._evaluate()
                # the pretrained-only model, to compare with the final one on the same episodes
                self.save_model(os.path.join(self.out, "checkpoints", "pretrained.safetensors"), self.last_eval)
                self._log(epsilon_at(0, cfg.eps_start, cfg.eps_end, cfg.eps_frames), 0.0)
                self.save_state()
            elif self.count.pretrained % PRETRAIN_SNAPSHOT_EVERY == 0:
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

            bar = tqdm(
                total=cfg.total_frames, initial=self.count.frames, unit="frame", dynamic_ncols=True, smoothing=0.05
            )
        t0 = time.perf_counter()
        wall0 = self.count.wall
        frames0 = self.count.frames
        row: dict[str, Any] = {}
        while self.count.frames < end:
            # 1) act epsilon-greedily from the stacked state
            eps = epsilon_at(self.count.frames, cfg.eps_start, cfg.eps_end, cfg.eps_frames)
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
                self.count.episodes += 1
            self.recent = self.recent[-200:]
            self.first = ended.copy()
            self.enc = self.policy.encode(obs)
            self.count.frames += N
            # 3) learn: keep updates at (frames - learning_starts) / train_every * updates_per_train
            if self.count.frames >= cfg.learning_starts and self.replay.valid_range()[1] > self.replay.valid_range()[0]:
                due = (self.count.frames - cfg.learning_starts) // cfg.train_every * cfg.updates_per_train + 1
                while self.count.updates < due:
                    self._update()
                    self.count.updates += 1
                    if (
                        self.target is not None
                        and self.count.updates % max(1, cfg.target_update_frames // cfg.train_every) == 0
                    ):
                        self.target.load_state_dict(self.qnet.state_dict())
            self.count.wall = wall0 + time.perf_counter() - t0
            # 4) bookkeeping on frame multiples (aligned so a resumed run does them at the same frames)
            crossed = lambda every: every > 0 and (self.count.frames // every) != ((self.count.frames - N) // every)  # noqa: E731
            if crossed(cfg.eval_every) or self.count.frames >= cfg.total_frames:
                self._evaluate()
            if crossed(cfg.log_every) or self.count.frames >= cfg.total_frames or self.last_eval is not None:
                fps = (self.count.frames - frames0) / max(self.count.wall - wall0, 1e-9)
                row = self._log(eps, fps)
            if bar is not None:
                bar.update(N)
                if self.count.frames % (N * 20) == 0:
                    rec = self.recent[-100:]
                    bar.set_postfix(
                        fps=f"{(self.count.frames - frames0) / max(self.count.wall - wall0, 1e-9):.0f}",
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

    def _batch(self, demo_only: bool) -> tuple[ReplayBatch, int]:
        """A minibatch and how many of its (leading) samples are demonstrations."""
        cfg = self.cfg
        if self.demo is None:
            return self.replay.sample(cfg.batch_size, self.rng), 0
        if demo_only:
            return self.demo.sample(cfg.batch_size, self.rng), cfg.batch_size
        n_demo = demo_count(cfg.batch_size, cfg.demo_fraction * self._anchor())
        if n_demo == 0:
            return self.replay.sample(cfg.batch_size, self.rng), 0
        d = self.demo.sample(n_demo, self.rng)
        own = self.replay.sample(cfg.batch_size - n_demo, self.rng)
        return ReplayBatch.mix(d, own), n_demo

    def _anchor(self) -> float:
        """Weight of the demonstration anchor in RL: 1, or fading linearly to 0 over cfg.demo_anneal_frames."""
        n = int(self.cfg.demo_anneal_frames)
        return 1.0 if n <= 0 else max(0.0, 1.0 - self.count.frames / n)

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
        s = self.policy.to_batch(b.state)
        s2 = self.policy.to_batch(b.next_state)
        a = torch.as_tensor(b.action, device=self.device)
        ret = torch.as_tensor(b.ret, device=self.device)
        disc = torch.as_tensor(b.discount, device=self.device)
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
            coef = cfg.margin_coef * (1.0 if demo_only else self._anchor())
            if coef > 0:
                loss = loss + coef * je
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
        res = evaluate_dqn(self.policy, self.cfg, seeds, covs, specs=self.eval_specs or None)
        self.last_eval = res
        if res["success"] > self.count.best:
            self.count.best = res["success"]
            self.save_model(os.path.join(self.out, "checkpoints", "best.safetensors"), res)
        self.save_model(os.path.join(self.out, "checkpoints", "last.safetensors"), res)

    def _log(self, eps: float, fps: float) -> dict[str, Any]:
        rec = self.recent[-100:]
        ev = self.last_eval
        row = {
            "frames": self.count.frames,
            "updates": self.count.updates,
            "episodes": self.count.episodes,
            "wall_s": round(self.count.wall, 2),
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
            "best_eval_success": round(max(self.count.best, 0.0), 4),
            "margin_loss": round(float(np.mean(self.margins[-100:])), 5) if self.margins else "",
            "demo_accuracy": round(float(np.mean(self.agree[-100:])), 4) if self.agree else "",
            "pretrain_updates": self.count.pretrained,
        }
        self.last_eval = None
        self.log.write(row)
        return row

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
            "frames": self.count.frames,
            "updates": self.count.updates,
            "eval": eval_result,
            "backbone_source": self.backbone_source,
            "pretrain_updates": self.count.pretrained,
            "demonstrations": self.demo_stats or None,
            "tier": sensor_tier(self.cfg.sensors),
            "rl_updates": self.count.updates,
            "rl_frames": self.count.frames,
            "wall_s": round(self.count.wall, 1),
            "train_episodes": self.cfg.train_episodes,
            "train_pool": len(self.env.core.episode_pool),
            "command": self.command,
            "init": self.init,
        } | ({"deviations": list(PRESET_DEVIATIONS[self.cfg.name])} if self.cfg.name in PRESET_DEVIATIONS else {})

    def model_tensors(self) -> dict[str, torch.Tensor]:
        t = {f"qnet.{k}": v for k, v in self.qnet.state_dict().items()}
        if self.policy.backbone is not None:
            t.update({f"backbone.{k}": v for k, v in self.policy.backbone.state_dict().items()})
        return t

    def save_model(self, path: str, eval_result: dict[str, Any] | None = None) -> None:
        save_checkpoint(path, self.model_tensors(), self.model_meta(eval_result))

    def _write_json(self, name: str, obj: Any, base: str | None = None) -> None:
        atomic_write_json(os.path.join(base or self.out, name), obj, sort_keys=True)

    def save_state(self) -> None:
        """A resumable snapshot in DIR/state, swapped in atomically (firenav.io.atomic_dir). Each part saves
        itself: the networks and optimizer (weights.safetensors), the replay and demonstration memories (.npz),
        the vector env (`FireVectorEnv.state_dict`: core arrays, stateful sensors, buildings, generators) and
        the trainer's counters and generator (state.json). Arrays are .npz, the rest JSON: no pickles. The
        layout (flat keys in state.json, the env's arrays unprefixed in env.npz) is the one every DQN run has
        written, so their snapshots resume; the encodings are the core's (`firenav.training.checkpoint`)."""
        from safetensors.torch import save_file

        with atomic_dir(os.path.join(self.out, "state")) as tmp:
            tensors = self.model_tensors()
            if self.target is not None:
                tensors.update({f"target.{k}": v for k, v in self.target.state_dict().items()})
            opt_tensors, opt = optimizer_tensors(self.opt)
            tensors.update(opt_tensors)
            tensors["torch_rng"] = torch.get_rng_state()
            save_file(
                {k: v.detach().cpu().contiguous() for k, v in tensors.items()}, os.path.join(tmp, "weights.safetensors")
            )
            self.replay.save(os.path.join(tmp, "replay.npz"))
            if self.demo is not None:
                self.demo.save(os.path.join(tmp, "demo.npz"))
            arrays, env = env_state_parts(self.env)
            stk = self.policy.stacker.buf
            arrays.update(first=self.first, ep_ret=self.ep_ret, **{f"enc__{k}": v for k, v in self.enc.items()})
            if stk is not None:
                arrays["stacker"] = stk
            np.savez(os.path.join(tmp, "env.npz"), **arrays)
            state = {
                **asdict(self.count),
                "recent": self.recent,
                "losses": self.losses[-100:],
                "qs": self.qs[-100:],
                "rng": self.rng.bit_generator.state,
                "env_rngs": env["rng_states"],
                "env_needs_reset": env["needs_reset"],
                "env_was_reset": env["was_reset"],
                "env_buildings": env["buildings"],
                "opt_param_groups": opt["param_groups"],
                "opt_state_keys": opt["keys"],
                "opt_scalar_keys": opt["scalars"],
                "config": json.loads(self.cfg.to_json()),
                "architecture_hash": architecture_hash(self.arch),
                "demo_stats": self.demo_stats,
                "margins": self.margins[-100:],
                "agree": self.agree[-100:],
            }
            self._write_json("state.json", state, str(tmp))

    def _restore(self) -> None:
        from safetensors.torch import load_file

        found = read_atomic_dir(os.path.join(self.out, "state"))
        if found is None:
            raise CheckpointError(
                f"--resume {self.out}: no resumable snapshot (missing {os.path.join(self.out, 'state')})"
            )
        d = str(found)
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
        opt = {"param_groups": st["opt_param_groups"], "keys": st["opt_state_keys"], "scalars": st["opt_scalar_keys"]}
        load_optimizer(self.opt, tensors, opt)
        torch.set_rng_state(tensors["torch_rng"])
        self.replay.load(os.path.join(d, "replay.npz"))
        if self.demo is not None:
            dpath = os.path.join(d, "demo.npz")
            if not os.path.exists(dpath):
                raise CheckpointError(f"--resume {self.out}: the snapshot has no demonstration memory ({dpath})")
            self.demo.load(dpath)
        with np.load(os.path.join(d, "env.npz"), allow_pickle=False) as npz:
            z = {k: npz[k].copy() for k in npz.files}
        env_meta = {
            "rng_states": st["env_rngs"],
            "needs_reset": st["env_needs_reset"],
            "was_reset": st.get("env_was_reset", True),
            "buildings": st.get("env_buildings"),
        }
        try:
            self.env.load_state_dict(env_state_from_parts(z, env_meta, self.env))
        except ValueError as exc:
            raise CheckpointError(f"--resume {self.out}: {exc}") from None
        self.first = z["first"]
        self.ep_ret = z["ep_ret"]
        self.enc = {k[5:]: v for k, v in z.items() if k.startswith("enc__")}
        self.policy.stacker.buf = z.get("stacker")
        self.rng.bit_generator.state = st["rng"]
        self.count = Counters(
            frames=int(st["frames"]),
            updates=int(st["updates"]),
            episodes=int(st["episodes"]),
            pretrained=int(st.get("pretrained", 0)),
            wall=float(st["wall"]),
            best=float(st["best"]),
        )
        self.recent = [tuple(x) for x in st["recent"]]
        self.losses, self.qs = list(st["losses"]), list(st["qs"])
        self.demo_stats = dict(st.get("demo_stats") or {})
        self.margins, self.agree = list(st.get("margins", [])), list(st.get("agree", []))

    def plot(self) -> None:
        """learning_curve.png from metrics.csv (train and eval success, return), written atomically."""
        plot_learning_curve(self.out, f"DQN ({self.cfg.name}) on {self.cfg.scenario}")


def load_run_config(out_dir: str) -> DQNConfig:
    path = os.path.join(out_dir, "config.json")
    if not os.path.exists(path):
        raise CheckpointError(f"--resume {out_dir}: no config.json (not a training run directory)")
    with open(path, encoding="utf-8") as f:
        return DQNConfig.from_dict(json.load(f))


def train(cfg: DQNConfig, out_dir: str, progress: bool = True, episode_pool: list | None = None) -> dict[str, Any]:
    """A new run: train `cfg` into `out_dir` (episode_pool: see `Trainer`)."""
    return Trainer(cfg, out_dir, resume=False, progress=progress, episode_pool=episode_pool).run()


def resume(out_dir: str, total_frames: int | None = None, progress: bool = True) -> dict[str, Any]:
    """Continue the run in `out_dir` where its last snapshot stopped (optionally to a new frame total)."""
    cfg = load_run_config(out_dir)
    if total_frames is not None:
        cfg = cfg.replace(total_frames=int(total_frames))
    return Trainer(cfg, out_dir, resume=True, progress=progress).run()


__all__ = [
    "METRICS",
    "Counters",
    "Policy",
    "ReplayBatch",
    "Trainer",
    "default_backbone_path",
    "demo_count",
    "env_kwargs",
    "epsilon_at",
    "eval_plan",
    "evaluate_dqn",
    "load_backbone",
    "margin_loss",
    "resolve_device",
    "resume",
    "stored_specs",
    "td_targets",
    "train",
]
