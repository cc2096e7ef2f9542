"""PPO over the native vector env, top to bottom in one place (CleanRL's ppo.py, Huang et al. 2022).

    imitate: the first bc_frames frames, DAgger (Ross et al. 2011): the teacher (`seen_waypoint` or the
             privileged `fire_waypoint`, an env sensor the network never reads) acts with probability beta
             falling from 1 to 0, the student otherwise; loss = cross-entropy to the teacher + value loss
    collect: num_envs envs x num_steps steps, actions sampled from the policy on the whole batch at once; with
             double_buffer on two half vector envs in turn, each half's env step in a worker thread while the
             network acts on the other half (`_collect`)
    learn:   GAE, update_epochs passes of clipped PPO over minibatches, entropy bonus, value loss, plus
             bc_coef x cross-entropy to the teacher fading to 0 over bc_anneal_frames
    track:   metrics.csv (+ TensorBoard), certified evaluation every eval_every frames (and at the end of
             imitation: the pretrained start, checkpoints/pretrained.safetensors), best checkpoint
    resume:  a snapshot in DIR/state at rollout boundaries (network, Adam, env(s), generators, the current
             observation): a resumed run continues bit for bit

Run folder: config.json, metrics.csv, eval_specs.json, checkpoints/{pretrained,best,last}.safetensors (+ .json),
state/, tb/ (when tensorboard imports). `frames` counts every env frame, imitation included; `rl_frames` and
`updates` only those of PPO.

Why one file of about 550 lines: one algorithm that reads top to bottom (imitate, collect, learn, track: CleanRL's
habit, issue 28); the shared parts already live in the training core.
"""

from __future__ import annotations

import copy
import json
import os
import sys
import time
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

import firenav
from firenav.agents.dqn.checkpoint import CheckpointError, save_checkpoint
from firenav.agents.expert import IDLE, expert_actions
from firenav.agents.ppo import ActorCritic, architecture, encode_obs, to_tensors
from firenav.io import atomic_write_json
from firenav.training.checkpoint import load_snapshot, save_snapshot
from firenav.training.config import PPOConfig
from firenav.training.evaluate import certified_specs, evaluate_certified
from firenav.training.focus import mix_pool
from firenav.training.logger import EPISODE_METRICS, MetricsLogger
from firenav.training.oracle_teacher import OracleTeacher, split_labels
from firenav.training.rollout import RolloutStorage

METRICS = (
    "frames",
    "rl_frames",
    "updates",
    "episodes",
    "wall_s",
    "fps",
    "phase",
    "policy_loss",
    "value_loss",
    "entropy",
    "approx_kl",
    "clip_frac",
    "imitation_loss",
    "teacher_agreement",
    *EPISODE_METRICS,
    "eval_departure",
    "best_eval_success",
)
"""Columns of metrics.csv, in order (eval_* empty on rows without an evaluation)."""

ROUND4_METRICS = ("ref_kl", "epochs")
"""Appended to METRICS only when a round-4 option is on (value_warmup_frames, kl_coef, target_kl): ref_kl is the
mean KL(pi || pi_start) over the update's minibatches, epochs the passes it made (target_kl may stop it early).
Runs without them keep the header they always had, so they resume as before."""

COUNTERS = ("frames", "rl_frames", "updates", "episodes", "wall", "best", "next_eval", "next_save", "next_log")


def env_kwargs(cfg: PPOConfig, train: bool) -> dict[str, Any]:
    """Keyword arguments of the training (shaped, with the teacher's sensor) or evaluation (sparse) envs."""
    sensors = tuple(cfg.sensors)
    if train and cfg.teacher:
        # the oracle teacher reads no sensor of its own: it labels from its tables and the route's action
        need = (cfg.oracle_route,) if cfg.teacher == "oracle" else (cfg.teacher,)
        sensors = sensors + tuple(k for k in need if k not in sensors)
    kw: dict[str, Any] = {"sensors": sensors, "max_steps": int(cfg.max_steps)}
    if train and cfg.scenario == "generated":
        # a new procedural building every episode, drawn by each env's rng; with a certified pool across buildings
        # every reset draws from the pool instead, which brings each episode's building (set_episode_pool)
        kw.update(plan=None, regenerate_each_episode=True, generator=dict(cfg.generator, seed=int(cfg.seed)))
    else:  # evaluation plays its fixed building's certified episodes
        kw["plan"] = cfg.scenario if train else cfg.eval_building
    if "thermal" in cfg.sensors:
        kw["camera_resolution"] = int(cfg.camera_resolution)
    if train:
        kw["fire_coverage"] = tuple(cfg.coverage)
        kw.update(cfg.train_shaping)
    return kw


def anchor_kl(logp: torch.Tensor, ref_logp: torch.Tensor) -> torch.Tensor:
    """Mean KL(pi || pi_ref) = sum_a pi(a) (log pi(a) - log pi_ref(a)) of log-probabilities [B, A] (the anchor
    of kl_coef: exactly 0 where the policy is its reference, > 0 wherever it differs)."""
    return (logp.exp() * (logp - ref_logp)).sum(1).mean()


class PPOTrainer:
    """One run in `out_dir`; `run()` trains to bc_frames + total_frames (resumable with resume=True)."""

    def __init__(
        self,
        cfg: PPOConfig,
        out_dir: str,
        resume: bool = False,
        episode_pool: list | None = None,
        quiet: bool = False,
        focus_pool: list | None = None,
    ) -> None:
        self.cfg, self.out, self.quiet = cfg, out_dir, quiet
        prog = "firenav" if sys.argv[0].endswith(("cli.py", "firenav")) else os.path.basename(sys.argv[0])
        self.command = " ".join([prog] + sys.argv[1:])
        if not resume and os.path.exists(os.path.join(out_dir, "state")):
            raise FileExistsError(f"{out_dir} already holds a run; use --resume {out_dir} or another --out")
        os.makedirs(os.path.join(out_dir, "checkpoints"), exist_ok=True)
        torch.set_num_threads(int(cfg.threads))
        torch.manual_seed(cfg.seed)
        self.rng = np.random.default_rng(cfg.seed)
        N = cfg.num_envs
        # the envs 0..N-1, as one vector env or (double_buffer) two halves, each its own vector env: env i is
        # seeded alike either way, and a vector env's env i behaves as a lone env of its seed (FireVectorEnv)
        H = N // 2
        self.parts = [slice(0, H), slice(H, N)] if cfg.double_buffer else [slice(0, N)]
        kw = env_kwargs(cfg, True)
        self.envs = [
            firenav.make_vec("firenav/Building-v0", sl.stop - sl.start, autoreset_mode="SameStep", **kw)
            for sl in self.parts
        ]
        self.env = self.envs[0]  # the one vector env when double_buffer is off
        #: share of the pool list's draws that come from the focus list (train_pool_focus; 0 when off)
        self.focus_share = 0.0
        if episode_pool and float(cfg.train_pool_focus) > 0 and not resume:
            if not focus_pool:
                raise ValueError("train_pool_focus > 0 needs the focus list (firenav train passes it)")
            n_pool = len(episode_pool)
            episode_pool, self.focus_share = mix_pool(list(episode_pool), list(focus_pool), cfg.train_pool_focus)
            self._say(
                f"focus: {len(focus_pool)} of {n_pool} pool episodes lost by the route rule, drawn "
                f"{self.focus_share:.3f} of the time ({len(episode_pool)} pool entries)"
            )
        if episode_pool:
            for env in self.envs:
                env.set_episode_pool(list(episode_pool))
        elif cfg.train_episodes == "certified" and not resume:
            raise ValueError("train_episodes 'certified' needs its episode pool (firenav train passes it)")
        #: the privileged oracle teacher, one per vector env (teacher 'oracle'): its programs run at resets
        self.oracles = (
            [
                OracleTeacher(env, cfg.oracle_slack, cfg.oracle_horizon, cfg.oracle_cache, cfg.oracle_labels == "set")
                for env in self.envs
            ]
            if cfg.teacher == "oracle"
            else []
        )
        #: run each half's env step in its own worker thread (double_buffer); False runs the same schedule
        #: inline, the sequential reference of the threaded path (tests)
        self.threaded = bool(cfg.double_buffer)
        #: teacher 'oracle' with labels 'set': the stored teacher values carry winning sets (`split_labels`)
        self.sets = cfg.teacher == "oracle" and cfg.oracle_labels == "set"
        self._pools: list[ThreadPoolExecutor] = []
        space = self.env.single_observation_space
        self.sensors = tuple(cfg.sensors)
        shapes = {k: tuple(space[k].shape) for k in self.sensors}
        self.arch = architecture(
            self.sensors, shapes, cfg.hidden, cfg.prior_scale, cfg.network, cfg.prior_sensor, cfg.critic
        )
        self.net = ActorCritic(self.arch)
        #: where the network started (init): {"init", "checkpoint", "sha256", "rl_frames", "rl_updates"}, or None
        self.init_info: dict[str, Any] | None = None
        if cfg.init and not resume:  # a resumed run's network comes from its snapshot
            self.init_info = self._load_init(cfg.init)
        self.opt = torch.optim.Adam(self.net.parameters(), lr=cfg.lr, eps=1e-5)
        #: the frozen start policy of the KL anchor (kl_coef > 0): the network as RL begins (copied again at the
        #: first RL update, after any imitation), part of the snapshot
        self.ref: ActorCritic | None = None
        if float(cfg.kl_coef) > 0:
            self.ref = copy.deepcopy(self.net).eval()
            for p in self.ref.parameters():
                p.requires_grad_(False)
        self.round4 = bool(cfg.value_warmup_frames or cfg.kl_coef or cfg.target_kl)
        self.metrics = METRICS + (ROUND4_METRICS if self.round4 else ())
        specs = {}
        for k in self.sensors:
            shape = tuple(space[k].shape)
            specs[k] = (shape, np.int8 if k == "seen_fire" else space[k].dtype)
        self.buf = RolloutStorage(cfg.num_steps, N, specs)
        self.eval_specs = None
        self.c = {k: 0 for k in COUNTERS}
        self.c.update(best=-1.0, wall=0.0, next_eval=cfg.eval_every, next_save=cfg.save_every, next_log=cfg.log_every)
        self.c["next_eval"] = cfg.bc_frames if cfg.bc_frames > 0 else cfg.eval_every
        if cfg.eval_during_imitation and cfg.bc_frames > 0:
            self.c["next_eval"] = min(cfg.eval_every, cfg.bc_frames)
        self._start_eval = not resume and cfg.bc_frames == 0 and cfg.prior_scale > 0
        self.recent: list[list[float]] = []  # (return, success, length) of recent training episodes
        self.ep_ret = np.zeros(N)
        self.ep_len = np.zeros(N, np.int64)
        self.stats: dict[str, float] = {}
        #: teacher 'oracle' with a residual prior: the share of the last update's labels that depart from the
        #: prior's route which the network's greedy action matches
        self.departure_agreement: float | None = None
        self.last_eval: dict[str, Any] | None = None
        #: seconds spent acting (network forward + sampling), in env.step, storing (+ teacher), learning (GAE +
        #: updates) and evaluating, since this process started (docs/PERFORMANCE.md); not state
        self.timing = {"act": 0.0, "env": 0.0, "store": 0.0, "learn": 0.0, "eval": 0.0}
        if resume:
            own, st = load_snapshot(os.path.join(out_dir, "state"), self._modules(), self.opt, self.envs)
            free = ("total_frames", "time_limit_s", "eval_every", "save_every", "log_every", "threads")
            learned = {k: v for k, v in json.loads(cfg.to_json()).items() if k not in free}
            try:  # through PPOConfig: fields added since the snapshot was made take their defaults
                saved = json.loads(PPOConfig.from_dict(st["config"]).to_json())
            except (TypeError, ValueError) as exc:
                raise CheckpointError(f"--resume {out_dir}: the snapshot's config does not load ({exc})") from None
            if {k: v for k, v in saved.items() if k not in free} != learned:
                raise CheckpointError(f"--resume {out_dir}: the snapshot was made with another config")
            self.c = {k: st["counters"][k] for k in COUNTERS}
            self.rng.bit_generator.state = st["rng"]
            self.recent = st["recent"]
            self.last_eval = st.get("last_eval")
            self.init_info = st.get("init_info")
            self.ep_ret, self.ep_len = own["ep_ret"], own["ep_len"]
            for oracle in self.oracles:  # tables are derived data: solved again (the fire ignores the heading)
                oracle.reset()
            self.enc = {k[4:]: v for k, v in own.items() if k.startswith("obs_")}
            self.teacher_now = own.get("teacher")
            self.log = MetricsLogger(out_dir, self.metrics, resume_rows=int(st["log_rows"]))
        else:
            atomic_write_json(os.path.join(out_dir, "config.json"), json.loads(cfg.to_json()), sort_keys=True)
            parts = []
            for h, (env, sl) in enumerate(zip(self.envs, self.parts, strict=True)):
                obs = env.reset(seed=[cfg.seed * 1000 + i for i in range(sl.start, sl.stop)])[0]
                if self.oracles:
                    self.oracles[h].reset()
                parts.append(self._observe(obs, h))
            # the newest observation of all N envs in stored form, and the teacher's action for it
            self.enc = {k: np.concatenate([p[0][k] for p in parts]) for k in self.sensors}
            self.teacher_now = np.concatenate([p[1] for p in parts]) if cfg.teacher else None
            self.log = MetricsLogger(out_dir, self.metrics)
        atomic_write_json(os.path.join(out_dir, "config.json"), json.loads(cfg.to_json()), sort_keys=True)

    # --- helpers ------------------------------------------------------------------------------------------
    def _load_init(self, name_or_path: str) -> dict[str, Any]:
        """Load a checkpoint's whole network (policy, value, separate critic) as the run's start (cfg.init);
        CheckpointError unless it has this run's architecture."""
        from firenav.agents.dqn.checkpoint import file_sha256, load_checkpoint, load_state_into
        from firenav.agents.ppo import resolve_checkpoint

        try:
            path = resolve_checkpoint(name_or_path)
        except (ValueError, FileNotFoundError, OSError) as exc:
            raise CheckpointError(f"--init {name_or_path}: {exc}") from None
        tensors, meta = load_checkpoint(path)
        theirs = meta.get("architecture") or {}
        if theirs != self.arch:
            diff = sorted(k for k in set(self.arch) | set(theirs) if theirs.get(k) != self.arch.get(k))
            raise CheckpointError(
                f"--init {name_or_path}: {path} has another network or inputs than this run (differs in "
                f"{', '.join(diff) or 'everything'}); it was made by: {meta.get('command', 'unknown')}"
            )
        load_state_into(self.net, tensors, "net.", path)
        info = {
            "init": name_or_path,
            "checkpoint": os.path.abspath(path),
            "sha256": file_sha256(path),
            "rl_frames": int(meta.get("rl_frames", 0) + (meta.get("init") or {}).get("rl_frames", 0)),
            "rl_updates": int(meta.get("rl_updates", 0) + (meta.get("init") or {}).get("rl_updates", 0)),
            "command": meta.get("command"),
        }
        self._say(f"init: {path} ({info['rl_frames']:,} RL frames before this run)")
        return info

    def _modules(self) -> dict[str, torch.nn.Module]:
        """What a snapshot holds of the networks: the learner's, and the KL anchor's frozen start when on."""
        return {"net": self.net} if self.ref is None else {"net": self.net, "ref": self.ref}

    def _observe(self, obs: dict[str, np.ndarray], h: int = 0) -> tuple[dict[str, np.ndarray], np.ndarray | None]:
        """An observation of half h in stored form, and the teacher's action for it."""
        cfg = self.cfg
        if not cfg.teacher:
            return encode_obs(obs, self.sensors), None
        # cut_off_action None: a cut-off route's action is its fire-ignoring move (expert_actions)
        cut = None if cfg.teacher_cut_off == "follow" else IDLE
        if cfg.teacher == "oracle":  # the route's action where it still wins, the oracle's where it loses
            return encode_obs(obs, self.sensors), self.oracles[h].labels(expert_actions(obs[cfg.oracle_route], cut))[0]
        return encode_obs(obs, self.sensors), expert_actions(obs[cfg.teacher], cut)

    def _say(self, text: str) -> None:
        if not self.quiet:
            print(text, file=sys.stderr, flush=True)

    def _bc_weight(self) -> float:
        cfg = self.cfg
        if cfg.bc_anneal_frames <= 0:
            return float(cfg.bc_coef)
        return float(cfg.bc_coef) * max(0.0, 1.0 - self.c["rl_frames"] / cfg.bc_anneal_frames)

    @torch.no_grad()
    def greedy(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        logits, _ = self.net(to_tensors(encode_obs(obs, self.sensors)))
        return logits.argmax(1).numpy()

    def evaluate(self) -> dict[str, Any]:
        cfg = self.cfg
        if self.eval_specs is None:
            covs = [cfg.eval_coverages[i % len(cfg.eval_coverages)] for i in range(cfg.eval_episodes)]
            self.eval_specs = certified_specs(
                cfg.eval_building, covs, cfg.max_steps, os.path.join(self.out, "eval_specs.json")
            )
        self.net.eval()
        res = evaluate_certified(self.greedy, self.eval_specs, env_kwargs(cfg, False), self.sensors)
        self.net.train()
        return res

    # --- the loop -----------------------------------------------------------------------------------------
    def run(self, stop_at: int | None = None, snapshot: bool = True) -> dict[str, Any]:
        self._open_workers()
        try:
            return self._run(stop_at, snapshot)
        finally:
            self._close_workers()

    def _run(self, stop_at: int | None, snapshot: bool) -> dict[str, Any]:
        cfg, buf = self.cfg, self.buf
        end = cfg.bc_frames + cfg.total_frames if stop_at is None else min(stop_at, cfg.bc_frames + cfg.total_frames)
        if self._start_eval:  # a residual policy's start is the route rule itself: evaluate it as the start
            self._start_eval = False
            self._evaluate_and_save()
        t_last = time.perf_counter()
        while self.c["frames"] < end:
            if cfg.time_limit_s > 0 and self.c["wall"] >= cfg.time_limit_s:
                self._say(f"time limit {cfg.time_limit_s:g} s reached at {self.c['frames']:,} frames")
                if self.c["next_eval"] - cfg.eval_every < self.c["frames"]:  # not evaluated at these frames yet
                    self._evaluate_and_save()
                if snapshot:
                    self.save_state()
                break
            imitating = self.c["frames"] < cfg.bc_frames
            beta = 1.0 - self.c["frames"] / cfg.bc_frames if imitating else 0.0
            # ---- collect ----
            self._collect(imitating, beta)
            t4 = time.perf_counter()
            with torch.no_grad():
                _, last_v = self.net(to_tensors(self.enc))
            adv, ret = buf.gae(last_v.numpy(), cfg.gamma, cfg.gae_lambda)
            # ---- learn ----
            self._update(buf, adv.reshape(-1), ret.reshape(-1), imitating)
            self.timing["learn"] += time.perf_counter() - t4
            self.c["frames"] += cfg.batch
            if not imitating:
                self.c["rl_frames"] += cfg.batch
            now = time.perf_counter()
            self.c["wall"] += now - t_last
            t_last = now
            # ---- track ----
            evaluated = False
            if self.c["frames"] >= self.c["next_eval"] or self.c["frames"] >= cfg.bc_frames + cfg.total_frames:
                t_last += self._evaluate_and_save()
                evaluated = True  # that row is this log point's
            if self.c["frames"] >= self.c["next_log"]:
                if not evaluated:
                    self._log()
                while self.c["next_log"] <= self.c["frames"]:
                    self.c["next_log"] += cfg.log_every
            if cfg.checkpoint_every and self.c["frames"] // cfg.checkpoint_every > (
                self.c["frames"] - cfg.batch
            ) // int(cfg.checkpoint_every):  # this rollout crossed a multiple of checkpoint_every
                ck = os.path.join(self.out, "checkpoints", f"frames_{self.c['frames']:09d}.safetensors")
                self.save_model(ck, self.last_eval if evaluated else None)
            if snapshot and (self.c["frames"] >= self.c["next_save"] or self.c["frames"] >= end):
                while self.c["next_save"] <= self.c["frames"]:
                    self.c["next_save"] += cfg.save_every
                self.save_state()
        self.log.close()
        return {
            "frames": self.c["frames"],
            "rl_frames": self.c["rl_frames"],
            "updates": self.c["updates"],
            "wall_s": round(self.c["wall"], 1),
            "best_eval_success": self.c["best"],
            "eval": self.last_eval,
            "timing_s": {k: round(v, 2) for k, v in self.timing.items()},
            **({"oracle": self.oracle_stats()} if self.oracles else {}),
        }

    def oracle_stats(self) -> dict[str, Any]:
        """The oracle teacher's labels since this process started (kept / departed from the route / nothing wins)
        and the seconds its fire replays and programs took."""
        n = sum(o.counts for o in self.oracles)
        eps = sum(o.timing["episodes"] for o in self.oracles)
        return {
            "labels": int(n.sum()),
            "kept": int(n[0]),
            "departed": int(n[1]),
            "lost": int(n[2]),
            "programs": int(eps),
            "cache_hits": int(sum(o.timing["hits"] for o in self.oracles)),
            "departure_agreement_last_update": self.departure_agreement,
            "rollout_s": round(sum(o.timing["rollout"] for o in self.oracles), 2),
            "program_s": round(sum(o.timing["program"] for o in self.oracles), 2),
        }

    def _collect(self, imitating: bool, beta: float) -> None:
        """Fill the rollout buffer: num_steps vector steps of every env, acting on the newest observations.

        The envs' halves (one: the whole vector env) go in turn: wait for half h's previous step, act on h,
        hand h's step to its worker, go on to the next half. With double_buffer the network acts on one half
        while the other's env step runs (the env kernels release the GIL). Each half's steps run in order on
        its own thread, every random draw (torch sampling, the imitation coin) is on this thread in one fixed
        order, and results are stored at their (t, env) place, so the rollout does not depend on the threads'
        timing: it equals the same schedule run inline (`threaded = False`). `timing["env"]` is the time spent
        waiting for env steps."""
        buf, T = self.buf, self.cfg.num_steps
        buf.reset()
        pending: list[Any] = [None] * len(self.parts)
        own = self.threaded and not self._pools  # called outside run(): workers for this rollout only
        if own:
            self._open_workers()
        pools = self._pools
        try:
            for t in range(T):
                for h, sl in enumerate(self.parts):
                    if pending[h] is not None:
                        self._finish(h, t - 1, pending[h])
                        pending[h] = None
                    t0 = time.perf_counter()
                    action = self._act(t, sl, imitating, beta)
                    t1 = time.perf_counter()
                    self.timing["act"] += t1 - t0
                    if pools:
                        pending[h] = pools[h].submit(self._step_part, h, action)
                    else:
                        pending[h] = self._step_part(h, action)
                        self.timing["env"] += time.perf_counter() - t1
            for h in range(len(self.parts)):
                self._finish(h, T - 1, pending[h])
                pending[h] = None
        except BaseException:
            for fut in pending:  # a failed rollout waits for its steps in flight before it raises
                if isinstance(fut, Future):
                    fut.exception()
            raise
        finally:
            if own:
                self._close_workers()
        buf.t = T

    def _open_workers(self) -> None:
        """One worker thread per half (double_buffer), kept for a whole run() (the kernels' OpenMP teams stay too)."""
        if self.threaded and not self._pools:
            self._pools = [ThreadPoolExecutor(1, thread_name_prefix=f"ppo-env{h}") for h in range(len(self.parts))]

    def _close_workers(self) -> None:
        for pool in self._pools:
            pool.shutdown(wait=True)
        self._pools = []

    def _act(self, t: int, sl: slice, imitating: bool, beta: float) -> np.ndarray:
        """Sample actions of envs `sl` from their newest observations; stores row t's acting part."""
        enc = {k: v[sl] for k, v in self.enc.items()}
        with torch.no_grad():
            logits, value = self.net(to_tensors(enc))
            logp_all = F.log_softmax(logits, 1)
            action = torch.multinomial(logp_all.exp(), 1).squeeze(1).numpy()
        teacher = None if self.teacher_now is None else self.teacher_now[sl]
        teacher_act = teacher if not self.sets else split_labels(teacher)[0]
        if imitating:
            action = np.where(self.rng.random(len(action)) < beta, teacher_act, action)
        logp = logp_all.gather(1, torch.as_tensor(action)[:, None]).squeeze(1).numpy()
        t0 = time.perf_counter()
        self.buf.put_step(t, sl, enc, action, logp, value.numpy(), teacher)
        self.timing["store"] += time.perf_counter() - t0
        return action

    def _step_part(self, h: int, action: np.ndarray) -> tuple:
        """Half h's env step and what the learner keeps of it (a worker thread's job under double_buffer: it
        touches nothing but half h's env)."""
        env = self.envs[h]
        obs, reward, term, trunc, info = env.step(action)
        done = term | trunc
        ended = np.flatnonzero(done)
        ok = info["final_info"]["outcome"][ended] == "success" if ended.size else np.zeros(0, np.bool_)
        if self.oracles and ended.size:  # the new episodes' programs (one per reset; labels are look-ups)
            self.oracles[h].reset(ended)
        enc, teacher = self._observe(obs, h)
        return enc, teacher, reward, done, trunc, ended, ok

    def _finish(self, h: int, t: int, res: tuple) -> None:
        """Store half h's step t: reward and done in the buffer, episode statistics, its newest observation."""
        if isinstance(res, Future):
            t0 = time.perf_counter()
            res = res.result()
            self.timing["env"] += time.perf_counter() - t0
        t0 = time.perf_counter()
        enc, teacher, reward, done, trunc, ended, ok = res
        sl = self.parts[h]
        cfg = self.cfg
        if cfg.timeout_cost:  # training shaping: running out of steps costs like fire (PPOConfig.timeout_cost)
            reward = reward - float(cfg.timeout_cost) * trunc
        if cfg.departure_cost:  # and leaving the teacher's route costs a little on every step it happens
            taught = self.buf.teacher[t, sl] if not self.sets else split_labels(self.buf.teacher[t, sl])[0]
            reward = reward - float(cfg.departure_cost) * (self.buf.actions[t, sl] != taught)
        self.buf.put_outcome(t, sl, reward, done)
        ep_ret, ep_len = self.ep_ret[sl], self.ep_len[sl]  # views
        ep_ret += reward
        ep_len += 1
        for i, good in zip(ended, ok, strict=True):  # only envs that ended: a few per step
            self.recent.append([float(ep_ret[i]), float(good), int(ep_len[i])])
            self.c["episodes"] += 1
        ep_ret[done] = 0.0
        ep_len[done] = 0
        self.recent = self.recent[-200:]
        for k in self.sensors:
            self.enc[k][sl] = enc[k]
        if teacher is not None:
            self.teacher_now[sl] = teacher
        self.timing["store"] += time.perf_counter() - t0

    def _update(self, buf: RolloutStorage, adv: np.ndarray, ret: np.ndarray, imitating: bool) -> None:
        cfg = self.cfg
        with torch.no_grad():  # the parameter-free part of the forward pass, once per rollout (not per epoch)
            obs = self.net.prepare(to_tensors(buf.flat()))
        if not imitating and self.c["rl_frames"] < int(cfg.value_warmup_frames):
            self._warm_value(obs, torch.as_tensor(ret))
            return
        ref_logp = None
        if self.ref is not None and not imitating:
            if self.c["updates"] == 0:  # the first PPO update: the anchor is the policy as it is now (after
                # imitation and value warm-up, which leaves the policy as it was)
                self.ref.load_state_dict(self.net.state_dict())
            with torch.no_grad():
                ref_logp = F.log_softmax(self.ref.forward_prepared(obs)[0], 1)
        act = torch.as_tensor(buf.actions.reshape(-1))
        old_logp = torch.as_tensor(buf.logp.reshape(-1))
        teach = torch.as_tensor(buf.teacher.reshape(-1))
        win = None  # labels='set': the mask [B, 5] of the actions that still win
        if self.sets:
            acts, masks = split_labels(buf.teacher.reshape(-1))
            teach = torch.as_tensor(acts)
            win = torch.as_tensor((masks[:, None] >> np.arange(5)) & 1 == 1)
        adv_t, ret_t = torch.as_tensor(adv), torch.as_tensor(ret)
        has_teacher = bool(cfg.teacher)
        dep_w = float(cfg.oracle_departure_weight)
        bc_w = 1.0 if imitating else self._bc_weight()
        acc: dict[str, list[float]] = {k: [] for k in ("pl", "vl", "ent", "kl", "cf", "il", "agree", "rk", "ep")}
        dep_hits = [0, 0]
        for epoch in range(cfg.update_epochs):
            if epoch and cfg.target_kl and not imitating:  # CleanRL's target_kl: the last epoch went too far
                if float(np.mean(acc["kl"][-(cfg.batch // cfg.minibatch_size) :])) > float(cfg.target_kl):
                    break
            acc["ep"].append(1.0)
            perm = torch.randperm(cfg.batch)
            for s in range(0, cfg.batch, cfg.minibatch_size):
                mb = perm[s : s + cfg.minibatch_size]
                logits, v = self.net.forward_prepared({k: x[mb] for k, x in obs.items()})
                logp_all = F.log_softmax(logits, 1)
                ent = -(logp_all.exp() * logp_all).sum(1).mean()
                v_loss = 0.5 * ((v - ret_t[mb]) ** 2).mean()
                loss = cfg.vf_coef * v_loss
                if has_teacher and bc_w > 0 and win is not None:  # the policy's mass on the winning set
                    m = win[mb]
                    per = -torch.logsumexp(logp_all.masked_fill(~m, float("-inf")), 1)
                    w = torch.where(teach[mb] != obs["rule"][mb], dep_w, 1.0) if dep_w != 1.0 else torch.ones_like(per)
                    il = (w * per).sum() / w.sum()
                    loss = loss + bc_w * il
                    acc["il"].append(il.item())
                elif has_teacher and bc_w > 0 and dep_w != 1.0:  # departures from the prior's route weigh more
                    w = torch.where(teach[mb] != obs["rule"][mb], dep_w, 1.0)
                    il = (w * F.nll_loss(logp_all, teach[mb], reduction="none")).sum() / w.sum()
                    loss = loss + bc_w * il
                    acc["il"].append(il.item())
                elif has_teacher and bc_w > 0:
                    il = F.nll_loss(logp_all, teach[mb])
                    loss = loss + bc_w * il
                    acc["il"].append(il.item())
                if not imitating:
                    logp = logp_all.gather(1, act[mb][:, None]).squeeze(1)
                    ratio = (logp - old_logp[mb]).exp()
                    a = adv_t[mb]
                    a = (a - a.mean()) / (a.std() + 1e-8)
                    pg = torch.max(-a * ratio, -a * ratio.clamp(1 - cfg.clip_coef, 1 + cfg.clip_coef)).mean()
                    loss = loss + pg - cfg.ent_coef * ent
                    if ref_logp is not None:  # the anchor: KL(pi || pi_start), never faded
                        rk = anchor_kl(logp_all, ref_logp[mb])
                        loss = loss + float(cfg.kl_coef) * rk
                        acc["rk"].append(rk.item())
                    with torch.no_grad():
                        acc["kl"].append(float(((ratio - 1) - (logp - old_logp[mb])).mean()))
                        acc["cf"].append(float(((ratio - 1).abs() > cfg.clip_coef).float().mean()))
                    acc["pl"].append(pg.item())
                    self.c["updates"] += 1
                self.opt.zero_grad(set_to_none=True)
                loss.backward()
                torch.nn.utils.clip_grad_norm_(self.net.parameters(), cfg.max_grad_norm)
                self.opt.step()
                acc["vl"].append(v_loss.item())
                acc["ent"].append(ent.item())
                if has_teacher and win is not None:  # agreement: the greedy action is in the winning set
                    acc["agree"].append(win[mb].gather(1, logits.argmax(1)[:, None]).float().mean().item())
                elif has_teacher:
                    acc["agree"].append((logits.argmax(1) == teach[mb]).float().mean().item())
                if self.oracles and "rule" in obs:  # how well the oracle's departures are learned (not a column)
                    dep = teach[mb] != obs["rule"][mb]
                    if win is not None:  # the route's action loses: is the greedy one in the winning set?
                        dep = ~win[mb].gather(1, obs["rule"][mb][:, None]).squeeze(1)
                        dep_hits[0] += int(win[mb][dep].gather(1, logits.argmax(1)[dep][:, None]).sum())
                    else:
                        dep_hits[0] += int((logits.argmax(1)[dep] == teach[mb][dep]).sum())
                    dep_hits[1] += int(dep.sum())
        names = {"pl": "policy_loss", "vl": "value_loss", "ent": "entropy", "kl": "approx_kl", "cf": "clip_frac"}
        names.update(il="imitation_loss", agree="teacher_agreement", rk="ref_kl")
        self.stats = {names[k]: float(np.mean(v)) for k, v in acc.items() if v and k != "ep"}
        if self.round4:
            self.stats["epochs"] = float(len(acc["ep"]))
        if dep_hits[1]:
            self.departure_agreement = dep_hits[0] / dep_hits[1]

    def _warm_value(self, obs: dict[str, torch.Tensor], ret: torch.Tensor) -> None:
        """Value warm-up (value_warmup_frames): the value loss alone, stepped on the value's own parameters
        (`ActorCritic.value_parameters`); every other gradient is dropped before Adam's step, and Adam skips a
        parameter without one, so the policy stays bit for bit the start's."""
        cfg = self.cfg
        vparams = self.net.value_parameters()
        own = {id(p) for p in vparams}
        others = [p for p in self.net.parameters() if id(p) not in own]
        vl = []
        for _ in range(cfg.update_epochs):
            perm = torch.randperm(cfg.batch)
            for s in range(0, cfg.batch, cfg.minibatch_size):
                mb = perm[s : s + cfg.minibatch_size]
                v = self.net.value_prepared({k: x[mb] for k, x in obs.items()})
                v_loss = 0.5 * ((v - ret[mb]) ** 2).mean()
                self.opt.zero_grad(set_to_none=True)
                (cfg.vf_coef * v_loss).backward()
                for p in others:
                    p.grad = None
                torch.nn.utils.clip_grad_norm_(vparams, cfg.max_grad_norm)
                self.opt.step()
                vl.append(v_loss.item())
        self.stats = {"value_loss": float(np.mean(vl)), "epochs": float(cfg.update_epochs)}

    def _log(self, ev: dict[str, Any] | None = None) -> None:
        rec = np.array(self.recent[-100:]) if self.recent else np.zeros((0, 3))
        row: dict[str, Any] = {k: self.c[k] for k in ("frames", "rl_frames", "updates", "episodes")}
        row.update(wall_s=round(self.c["wall"], 2), fps=round(self.c["frames"] / max(self.c["wall"], 1e-9), 1))
        row["phase"] = "imitate" if self.c["frames"] <= self.cfg.bc_frames and self.cfg.bc_frames else "rl"
        if row["phase"] == "rl" and 0 < self.c["rl_frames"] <= int(self.cfg.value_warmup_frames):
            row["phase"] = "warmup"
        row.update(self.stats)
        if len(rec):
            row.update(
                train_return=float(rec[:, 0].mean()),
                train_success=float(rec[:, 1].mean()),
                train_length=float(rec[:, 2].mean()),
            )
        if ev is not None:
            row.update(
                eval_success=ev["success"],
                eval_return=ev["return"],
                eval_length=ev["length"],
                eval_departure=ev["departure"],
            )
        row["best_eval_success"] = self.c["best"]
        self.log.write(row)
        if self.oracles:
            self._say(f"frames {self.c['frames']:,}: oracle teacher {json.dumps(self.oracle_stats())}")

    def _evaluate_and_save(self) -> float:
        """Certified evaluation, best / pretrained / last checkpoints; returns its seconds (not training time)."""
        t0 = time.perf_counter()
        cfg = self.cfg
        ev = self.evaluate()
        self.last_eval = ev
        ck = os.path.join(self.out, "checkpoints")
        pretrained = self.c["rl_frames"] == 0
        if pretrained:
            self.save_model(os.path.join(ck, "pretrained.safetensors"), ev)
        if ev["success"] > self.c["best"]:
            self.c["best"] = ev["success"]
            self.save_model(os.path.join(ck, "best.safetensors"), ev)
        self.save_model(os.path.join(ck, "last.safetensors"), ev)
        self._say(
            f"frames {self.c['frames']:,} (rl {self.c['rl_frames']:,}): certified success {ev['success']:.3f}, "
            f"departure {ev['departure']:.3f}, {self.c['frames'] / max(self.c['wall'], 1e-9):,.0f} frames/s"
        )
        self._log(ev)
        while self.c["next_eval"] <= self.c["frames"]:
            self.c["next_eval"] += cfg.eval_every
        if cfg.eval_during_imitation and self.c["frames"] < cfg.bc_frames:  # the end of imitation is evaluated too
            self.c["next_eval"] = min(self.c["next_eval"], cfg.bc_frames)
        dt = time.perf_counter() - t0
        self.timing["eval"] += dt
        self.c["wall"] += dt  # evaluation is part of end-to-end wall-clock
        return dt

    # --- checkpoints ----------------------------------------------------------------------------------------
    def model_meta(self, ev: dict[str, Any] | None) -> dict[str, Any]:
        from firenav.agents.base import tier_of_sensors

        return {
            "architecture": self.arch,
            "sensors": list(self.sensors),
            "tier": tier_of_sensors(self.sensors),
            "config": json.loads(self.cfg.to_json()),
            "agent_env_kwargs": {"camera_resolution": int(self.cfg.camera_resolution)}
            if "thermal" in self.sensors
            else {},
            "frames": int(self.c["frames"]),
            "imitation_frames": int(min(self.c["frames"], self.cfg.bc_frames)),
            "rl_frames": int(self.c["rl_frames"]),
            "rl_updates": int(self.c["updates"]),
            "wall_s": round(float(self.c["wall"]), 1),
            "command": self.command,
            "teacher": self.cfg.teacher,
            **({"init": self.init_info} if self.init_info else {}),
            **({"oracle_labels": self.oracle_stats()} if self.oracles else {}),
            "eval": ev,
        }

    def save_model(self, path: str, ev: dict[str, Any] | None = None) -> None:
        save_checkpoint(path, {f"net.{k}": v for k, v in self.net.state_dict().items()}, self.model_meta(ev))

    def save_state(self) -> None:
        arrays = {"ep_ret": self.ep_ret, "ep_len": self.ep_len, **{f"obs_{k}": v for k, v in self.enc.items()}}
        if self.teacher_now is not None:
            arrays["teacher"] = self.teacher_now
        state = {
            "config": json.loads(self.cfg.to_json()),
            "counters": self.c,
            "rng": self.rng.bit_generator.state,
            "recent": self.recent,
            "last_eval": self.last_eval,
            "log_rows": self.log.rows,
            "init_info": self.init_info,
        }
        save_snapshot(os.path.join(self.out, "state"), self._modules(), self.opt, self.envs, arrays, state)


def load_run_config(run_dir: str) -> PPOConfig:
    path = os.path.join(run_dir, "config.json")
    if not os.path.exists(path):
        raise CheckpointError(f"--resume {run_dir}: no config.json (not a run folder)")
    with open(path, encoding="utf-8") as f:
        return PPOConfig.from_dict(json.load(f))


def is_ppo_run(run_dir: str) -> bool:
    try:
        with open(os.path.join(run_dir, "config.json"), encoding="utf-8") as f:
            return json.load(f).get("algo") == "ppo"
    except (OSError, ValueError):
        return False


def export_model(src: str, dst: str, note: str = "") -> dict[str, Any]:
    """Ship a run's checkpoint (e.g. runs/X/checkpoints/best.safetensors) as dst with its metadata kept and
    `shipped_from` / `ship_note` added; returns the metadata."""
    from firenav.agents.dqn.checkpoint import load_checkpoint

    tensors, meta = load_checkpoint(src)
    meta = dict(meta, shipped_from=src)
    if note:
        meta["ship_note"] = note
    meta.pop("format", None)
    save_checkpoint(dst, tensors, meta)
    return meta
