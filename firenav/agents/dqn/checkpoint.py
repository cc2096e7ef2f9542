"""Checkpoints: safetensors weights with the JSON metadata embedded (and written beside them as NAME.json).

The metadata holds the training config, the sensors and env keyword arguments the policy needs, the observation
shapes and the architecture (with its hash). Nothing is pickled; loading never runs code from the file.
"""

from __future__ import annotations

import hashlib
import json
import os
from typing import Any

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, safe_open, save_file

from firenav.io import atomic_path, atomic_write_text

FORMAT = "firenav-dqn-1"


class CheckpointError(ValueError):
    """A checkpoint that is missing, truncated, or does not fit the env / network it is loaded into."""


def _atomic_save(tensors: dict[str, torch.Tensor], meta: dict[str, Any], path: str) -> None:
    with atomic_path(path) as tmp:
        save_file(
            {k: v.detach().cpu().contiguous() for k, v in tensors.items()},
            str(tmp),
            metadata={"firenav": json.dumps(meta)},
        )


def save_checkpoint(path: str, tensors: dict[str, torch.Tensor], meta: dict[str, Any]) -> None:
    """Write PATH (.safetensors) and PATH minus suffix + .json, both atomically."""
    meta = dict(meta, format=FORMAT)
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    _atomic_save(tensors, meta, path)
    atomic_write_text(os.path.splitext(path)[0] + ".json", json.dumps(meta, indent=2, sort_keys=True))


def read_metadata(path: str) -> dict[str, Any]:
    """The metadata of a checkpoint file; CheckpointError for a missing, truncated or foreign file."""
    if not os.path.exists(path):
        raise CheckpointError(f"checkpoint {path} does not exist")
    if not os.path.isfile(path):
        raise CheckpointError(f"checkpoint {path} is not a file")
    try:
        with safe_open(path, framework="pt") as f:
            raw = (f.metadata() or {}).get("firenav")
    except (SafetensorError, OSError, ValueError) as exc:
        raise CheckpointError(f"checkpoint {path} is truncated or not a safetensors file ({exc})") from None
    if raw is None:
        raise CheckpointError(f"checkpoint {path} has no firenav metadata (not a firenav DQN checkpoint)")
    try:
        meta = json.loads(raw)
    except json.JSONDecodeError as exc:
        raise CheckpointError(f"checkpoint {path} has corrupt metadata ({exc})") from None
    if meta.get("format") != FORMAT:
        raise CheckpointError(f"checkpoint {path} has format {meta.get('format')!r}, expected {FORMAT!r}")
    return meta


def load_checkpoint(path: str) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
    """(tensors, metadata) of a checkpoint; CheckpointError for a missing or truncated file. A checkpoint that
    refers to its frozen backbone (`backbone_ref`, written by `strip_backbone`) gets the referenced file's
    `backbone.*` tensors, after checking the file's SHA-256."""
    meta = read_metadata(path)
    try:
        tensors = load_file(path)
    except (SafetensorError, OSError, ValueError, RuntimeError) as exc:
        raise CheckpointError(f"checkpoint {path} is truncated or corrupt ({exc})") from None
    ref = meta.get("backbone_ref")
    if ref is not None:
        tensors.update(_referenced_backbone(path, ref))
    return tensors, meta


def file_sha256(path: str) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _models_dir() -> str:
    return os.path.join(os.path.dirname(os.path.dirname(__file__)), "models")


def _referenced_backbone(path: str, ref: dict[str, Any]) -> dict[str, torch.Tensor]:
    """The `backbone.*` tensors of the file a stripped checkpoint names: looked up beside the checkpoint, then
    among the shipped models; the file's SHA-256 must be the one recorded at export."""
    try:
        name, digest = str(ref["file"]), str(ref["sha256"])
    except (KeyError, TypeError):
        raise CheckpointError(f"checkpoint {path} has a malformed backbone_ref {ref!r}") from None
    if os.path.basename(name) != name:
        raise CheckpointError(f"checkpoint {path}: backbone_ref file {name!r} must be a bare file name")
    places = [os.path.join(os.path.dirname(os.path.abspath(path)), name), os.path.join(_models_dir(), name)]
    found = next((p for p in places if os.path.isfile(p)), None)
    if found is None:
        raise CheckpointError(f"checkpoint {path} needs its frozen backbone {name}, found in none of {places}")
    actual = file_sha256(found)
    if actual != digest:
        raise CheckpointError(
            f"checkpoint {path} was exported with backbone {name} of SHA-256 {digest[:12]}..., but {found} has "
            f"another ({actual[:12]}...): the backbone was retrained since; use the checkpoint's own copy"
        )
    return _backbone_tensors(found)


def _backbone_tensors(path: str) -> dict[str, torch.Tensor]:
    """The `backbone.*` tensors of a backbone file (from `firenav backbone train`)."""
    try:
        tensors = load_file(path)
    except (SafetensorError, OSError, ValueError, RuntimeError) as exc:
        raise CheckpointError(f"backbone {path} is truncated or corrupt ({exc})") from None
    return {k: v for k, v in tensors.items() if k.startswith("backbone.")}


def strip_backbone(src: str, dst: str, backbone: str) -> dict[str, Any]:
    """Copy checkpoint `src` to `dst` without its `backbone.*` tensors, recording `backbone` (a file beside
    `dst` or among the shipped models) and its SHA-256 as `backbone_ref`: a frozen backbone is shipped once,
    not inside every model. CheckpointError unless the checkpoint's backbone equals that file's exactly.
    Returns the new metadata."""
    tensors, meta = load_checkpoint(src)
    own = {k: v for k, v in tensors.items() if k.startswith("backbone.")}
    if not own:
        raise CheckpointError(f"checkpoint {src} has no backbone tensors to strip")
    ref_tensors = _backbone_tensors(backbone)
    differ = sorted(
        k
        for k in set(own) | set(ref_tensors)
        if k not in own or k not in ref_tensors or not torch.equal(own[k].float(), ref_tensors[k].float())
    )
    if differ:
        raise CheckpointError(
            f"checkpoint {src}'s backbone differs from {backbone} ({len(differ)} tensors, e.g. {differ[0]}): "
            "keep it inside the checkpoint"
        )
    kept = {k: v for k, v in tensors.items() if not k.startswith("backbone.")}
    meta = dict(meta, backbone_ref={"file": os.path.basename(backbone), "sha256": file_sha256(backbone)})
    save_checkpoint(dst, kept, meta)
    return meta


def check_obs_shapes(meta: dict[str, Any], obs_shapes: dict[str, tuple[int, ...]], where: str) -> None:
    """CheckpointError naming each sensor missing from the env or of another shape than the checkpoint's."""
    want = {k: tuple(v) for k, v in meta["architecture"]["obs_shapes"].items()}
    problems = []
    for k, s in want.items():
        if k not in obs_shapes:
            problems.append(f"sensor {k!r} {s} is missing from the env")
        elif tuple(obs_shapes[k]) != s:
            problems.append(f"sensor {k!r} has shape {tuple(obs_shapes[k])} in the env but {s} in the checkpoint")
    if problems:
        raise CheckpointError(f"checkpoint {where} does not match the env: " + "; ".join(problems))


def load_state_into(module: torch.nn.Module, tensors: dict[str, torch.Tensor], prefix: str, where: str) -> None:
    """Load tensors under `prefix` into module; CheckpointError listing missing / unexpected / mis-shaped ones."""
    sub = {k[len(prefix) :]: v for k, v in tensors.items() if k.startswith(prefix)}
    own = module.state_dict()
    missing = sorted(set(own) - set(sub))
    extra = sorted(set(sub) - set(own))
    shaped = sorted(k for k in set(own) & set(sub) if tuple(own[k].shape) != tuple(sub[k].shape))
    if missing or extra or shaped:
        raise CheckpointError(
            f"checkpoint {where} does not match the network architecture: missing {missing[:4]}, unexpected "
            f"{extra[:4]}, wrong shape {shaped[:4]}"
        )
    module.load_state_dict(sub)


def save_half(src: str, dst: str, note: str = "") -> dict[str, Any]:
    """Copy checkpoint `src` to `dst` with its float32 tensors stored as float16 (half the file; loading casts
    them back to float32), metadata kept and marked `stored_dtype: float16`. For shipping large models such as
    the paper network (`dqn-paper`: 62 MB -> 31 MB, 17 MB with `strip_backbone`). Returns the new metadata."""
    tensors, meta = load_checkpoint(src)
    half = {k: (v.half() if v.dtype == torch.float32 else v) for k, v in tensors.items()}
    meta = dict(meta, stored_dtype="float16", shipped_from=os.path.basename(src))
    if note:
        meta["ship_note"] = note
    save_checkpoint(dst, half, meta)
    return meta


def update_metadata(path: str, updates: dict[str, Any]) -> dict[str, Any]:
    """Rewrite checkpoint `path` (and its .json) with `updates` merged into its metadata, the tensors exactly as
    stored (a referenced backbone stays referenced): how a shipped model's card gains its ablation table or a
    `ship_note`. Both files are replaced atomically. Returns the new metadata."""
    meta = read_metadata(path)
    try:
        tensors = load_file(path)  # the file's own tensors only: no referenced backbone is pulled in
    except (SafetensorError, OSError, ValueError, RuntimeError) as exc:
        raise CheckpointError(f"checkpoint {path} is truncated or corrupt ({exc})") from None
    meta = dict(meta, **updates)
    save_checkpoint(path, tensors, meta)
    return meta


def resolve_model_file(
    name_or_path: str,
    shipped: dict[str, str],
    models_dir: str,
    prefix: str,
    run_files: tuple[str, ...] = ("checkpoints/best.safetensors", "checkpoints/last.safetensors"),
) -> str:
    """The checkpoint file of a shipped agent name (a key of `shipped`: file names under `models_dir`), of
    'PREFIX:PATH' or of PATH: a .safetensors file, or a run folder whose first existing `run_files` entry is
    used. CheckpointError naming what is missing. Shared by the DQN and PPO agents."""
    if name_or_path in shipped:
        path = os.path.join(models_dir, shipped[name_or_path])
        if not os.path.exists(path):
            raise CheckpointError(f"the shipped model {path} of agent {name_or_path!r} is missing from the package")
        return path
    path = name_or_path[len(prefix) + 1 :] if name_or_path.startswith(prefix + ":") else name_or_path
    if os.path.isdir(path):
        for cand in run_files:
            if os.path.exists(os.path.join(path, cand)):
                return os.path.join(path, cand)
        raise CheckpointError(f"run folder {path} holds no checkpoints (none of {', '.join(run_files)})")
    if not os.path.exists(path):
        raise CheckpointError(f"checkpoint {path} does not exist (agent {name_or_path!r})")
    return path
