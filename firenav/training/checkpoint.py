"""Run snapshots through each part's own state: network and optimizer `state_dict`s (safetensors), the native
vector env's `state_dict()` (arrays as .npz, generator states as JSON), the learner's arrays and counters.
Nothing is pickled. A snapshot folder is swapped in atomically (`firenav.io.atomic_dir`), so an interrupted save
leaves the previous one whole. Usable by any learner: PPO writes `save_snapshot`'s layout; DQN keeps the layout
its runs have always written (`firenav.training.dqn.Trainer.save_state`) with these same encodings.
"""

from __future__ import annotations

import json
import os
from typing import Any

import numpy as np
import torch
from safetensors.torch import load_file, save_file

from firenav.agents.dqn.checkpoint import CheckpointError, load_state_into
from firenav.io import atomic_dir, atomic_write_json, read_atomic_dir


def optimizer_tensors(opt: torch.optim.Optimizer) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
    """An optimizer's state_dict split into tensors (`opt.I.KEY`) and JSON (param groups, which keys are scalars)."""
    sd = opt.state_dict()
    tensors: dict[str, torch.Tensor] = {}
    scalars: dict[str, list[str]] = {}
    for i, st in sd["state"].items():
        for k, v in st.items():
            tensors[f"opt.{i}.{k}"] = v if torch.is_tensor(v) else torch.tensor(v)
        scalars[str(i)] = sorted(k for k, v in st.items() if not torch.is_tensor(v))
    meta = {"param_groups": sd["param_groups"], "keys": {str(i): sorted(st) for i, st in sd["state"].items()}}
    meta["scalars"] = scalars
    return tensors, meta


def load_optimizer(opt: torch.optim.Optimizer, tensors: dict[str, torch.Tensor], meta: dict[str, Any]) -> None:
    state: dict[int, dict[str, Any]] = {}
    for i, keys in meta["keys"].items():
        scal = set(meta["scalars"][i])
        state[int(i)] = {k: (tensors[f"opt.{i}.{k}"].item() if k in scal else tensors[f"opt.{i}.{k}"]) for k in keys}
    opt.load_state_dict({"state": state, "param_groups": meta["param_groups"]})


def env_state_parts(env) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """A `FireVectorEnv.state_dict()` split into arrays (.npz) and JSON."""
    st = env.state_dict()
    arrays = {f"core__{k}": v for k, v in st["core"].items()}
    arrays["core__kind"] = st["kind"]
    for name, sensor_state in st["sensors"].items():
        arrays.update({f"sensor__{name}__{k}": v for k, v in sensor_state.items()})
    if st.get("episode_pool") is not None:
        arrays["episode_pool"] = st["episode_pool"]
    if st.get("episode_pool_building") is not None:  # a pool across buildings: each item's building
        arrays["episode_pool_building"] = st["episode_pool_building"]
    meta = {
        "rng_states": st["rng_states"],
        "needs_reset": st["needs_reset"].tolist(),
        "was_reset": st["was_reset"],
        "buildings": st.get("buildings"),
    }
    if st.get("episode_pool_buildings") is not None:
        meta["episode_pool_buildings"] = st["episode_pool_buildings"]
    return arrays, meta


def env_state_from_parts(z: dict[str, np.ndarray], meta: dict[str, Any], env) -> dict[str, Any]:
    # snapshots written before state_dict() also hold the core's scratch arrays (core___sb, ...): not state
    core = {k[6:]: z[k] for k in z if k.startswith("core__") and not k.startswith("core___")}
    sensors: dict[str, dict[str, np.ndarray]] = {}
    for k in z:
        if k.startswith("sensor__"):
            name, key = k[8:].split("__", 1)
            sensors.setdefault(name, {})[key] = z[k]
    return {
        "kind": core.pop("kind", env.core.kind),
        "core": core,
        "sensors": sensors,
        "rng_states": meta["rng_states"],
        "needs_reset": meta["needs_reset"],
        "was_reset": meta["was_reset"],
        "buildings": meta.get("buildings"),
        "episode_pool": z.get("episode_pool"),
        "episode_pool_buildings": meta.get("episode_pool_buildings"),
        "episode_pool_building": z.get("episode_pool_building"),
    }


def _env_list(env) -> list:
    return list(env) if isinstance(env, (list, tuple)) else [env]


def save_snapshot(
    folder: str,
    modules: dict[str, torch.nn.Module],
    optimizer: torch.optim.Optimizer,
    env,
    arrays: dict[str, np.ndarray],
    state: dict[str, Any],
) -> None:
    """Write folder (atomically): weights.safetensors (modules as `NAME.*`, optimizer, torch RNG), env.npz (the
    env's arrays + the learner's `arrays` as `own__*`), state.json (the learner's `state` + env JSON).

    `env` may be a list of vector envs (a double-buffered learner's two halves): the first is stored as a single
    env is, the others' arrays under `envI__` and their JSON under `envI` (I = 1, 2, ...)."""
    with atomic_dir(folder) as tmp:
        tensors: dict[str, torch.Tensor] = {}
        for name, mod in modules.items():
            tensors.update({f"{name}.{k}": v for k, v in mod.state_dict().items()})
        otens, ometa = optimizer_tensors(optimizer)
        tensors.update(otens)
        tensors["torch_rng"] = torch.get_rng_state()
        save_file(
            {k: v.detach().cpu().contiguous() for k, v in tensors.items()}, os.path.join(tmp, "weights.safetensors")
        )
        envs = _env_list(env)
        earr, emeta = env_state_parts(envs[0])
        extra: dict[str, Any] = {"env_count": len(envs)}
        for i, e in enumerate(envs[1:], start=1):
            a, m = env_state_parts(e)
            earr.update({f"env{i}__{k}": v for k, v in a.items()})
            extra[f"env{i}"] = m
        earr.update({f"own__{k}": v for k, v in arrays.items()})
        np.savez(os.path.join(tmp, "env.npz"), **earr)
        atomic_write_json(
            os.path.join(tmp, "state.json"), {**state, "env": emeta, **extra, "optimizer": ometa}, sort_keys=True
        )


def load_snapshot(
    folder: str, modules: dict[str, torch.nn.Module], optimizer: torch.optim.Optimizer, env
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Restore what `save_snapshot` wrote into modules, optimizer, torch RNG and env (or the list of envs it was
    saved with); returns (arrays, state) of the learner. CheckpointError when the snapshot is missing, truncated
    or does not fit."""
    found = read_atomic_dir(folder)
    if found is None:
        raise CheckpointError(f"no resumable snapshot in {folder}")
    d = str(found)
    try:
        with open(os.path.join(d, "state.json"), encoding="utf-8") as f:
            state = json.load(f)
        tensors = load_file(os.path.join(d, "weights.safetensors"))
        with np.load(os.path.join(d, "env.npz"), allow_pickle=False) as z:
            arrs = {k: z[k].copy() for k in z.files}
    except (OSError, ValueError) as exc:
        raise CheckpointError(f"snapshot {d} is missing or truncated ({exc})") from None
    envs = _env_list(env)
    saved_count = int(state.get("env_count", 1))  # snapshots before double buffering hold one env
    if saved_count != len(envs):
        raise CheckpointError(
            f"snapshot {d} holds {saved_count} vector env(s), this learner has {len(envs)} (double_buffer differs?)"
        )
    for name, mod in modules.items():
        load_state_into(mod, tensors, f"{name}.", d)
    load_optimizer(optimizer, tensors, state["optimizer"])
    torch.set_rng_state(tensors["torch_rng"])
    own = {k[5:]: v for k, v in arrs.items() if k.startswith("own__")}
    extra = tuple(f"env{i}__" for i in range(1, len(envs)))
    env_arrays = {k: v for k, v in arrs.items() if not k.startswith(("own__", *extra))}
    try:
        envs[0].load_state_dict(env_state_from_parts(env_arrays, state["env"], envs[0]))
        for i, e in enumerate(envs[1:], start=1):
            p = f"env{i}__"
            part = {k[len(p) :]: v for k, v in arrs.items() if k.startswith(p)}
            e.load_state_dict(env_state_from_parts(part, state[f"env{i}"], e))
    except (ValueError, KeyError) as exc:
        raise CheckpointError(f"snapshot {d}: {exc}") from None
    return own, state
