"""Demonstrations as Minari datasets: writing episodes as they finish, validated loading, merge and split, and
the checks and reward recomputation that training from recordings needs (the memory itself is built by
`firenav.training.demonstrations.demo_memory`). It sits below every package that reads or writes datasets
(the trainer, `firenav play`, `firenav demos`), so none of them imports another upwards.

A DATASET argument is a directory in Minari's layout (``DIR/data/metadata.json``, one sub-directory per episode,
Arrow backend, no JPEG: observations are stored bit for bit). Its name must be a Minari id (``NAME-vN``), so
``MINARI_DATASETS_PATH=$(dirname DIR) python -c "import minari; minari.load_dataset('NAME-vN')"`` opens it too.
A bare Minari id (``human-v0``) that is not an existing directory means ``firenav/human-v0`` in Minari's own
dataset root (``MINARI_DATASETS_PATH`` or ``~/.minari/datasets``), firenav's namespace there (or the plain id
there when such a dataset already exists). A dataset directory inside a namespace folder (one named ``firenav``,
or one holding Minari's ``namespace_metadata.json``) stores the namespaced id ``NAMESPACE/NAME-vN``, so
``minari.list_local_datasets()`` finds it where it lies.

Per step, ``infos`` hold the env's outcome, position, heading, heat dose, fire coverage, geodesic distance to the
target, distance to the nearest fire, bumps and step count (``INFO_KEYS``); per episode, Minari's episode
metadata hold the reset seed and options (start, target, heading, fire seed, coverage: enough to replay it) and
firenav's ``outcome`` (the env's, or ``quit`` / ``restarted`` / ``skipped`` when a player left it midway). The
dataset's metadata hold a ``firenav`` block: plan fingerprint, scenario, sensors, env arguments, reward settings,
firenav version and the producer (``human`` or an agent's name).

Why one file of about 750 lines: one file format (Minari datasets: write, validate, merge, split, recompute rewards)
and its checks with their error messages.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces

from firenav.io import atomic_write_text

#: per-step info entries stored with every episode (name -> dtype; outcome is a string)
INFO_KEYS: dict[str, Any] = {
    "outcome": str,
    "position": np.int32,
    "heading": np.int32,
    "heat_dose": np.float32,
    "fire_coverage": np.float32,
    "distance_to_target": np.int32,
    "fire_distance": np.float32,
    "bumps": np.int32,
    "steps": np.int32,
}
#: episode-level outcomes: the env's, plus how a player can leave an episode before it ends
OUTCOMES = ("success", "burnt", "incapacitated", "timeout", "quit", "restarted", "skipped")
#: the shaping terms `shaped_rewards` can recompute from the stored infos (EnvConfig field names)
SHAPING_KEYS = ("step_cost", "bump_cost", "progress_coef", "near_fire_coef", "near_fire_radius", "heat_dose_coef")
FORMAT = "firenav-demos 1"
_ID_RE = re.compile(r"^[-_\w]+-v\d+$")
NAMESPACE = "firenav"
"""Minari namespace of firenav's datasets: a bare NAME-vN means NAMESPACE/NAME-vN in Minari's dataset root."""


__all__ = [
    "DatasetError",
    "DemoWriter",
    "Episode",
    "EpisodeRecorder",
    "FORMAT",
    "INFO_KEYS",
    "OUTCOMES",
    "SHAPING_KEYS",
    "check_spaces",
    "dataset_root",
    "firenav_metadata",
    "load_episodes",
    "merge",
    "open_dataset",
    "shaped_rewards",
    "split",
    "summary",
    "validate",
]


class DatasetError(ValueError):
    """A dataset that cannot be used, with the file (or argument) that is wrong and why."""


# --- locating datasets ----------------------------------------------------------------------------------------
def dataset_root(arg: str | os.PathLike[str]) -> Path:
    """The directory of a DATASET argument (see the module docstring); DatasetError on a name Minari rejects."""
    s = str(arg)
    p = Path(s).expanduser()
    if _ID_RE.match(s) and not p.exists():  # a bare Minari id: firenav's namespace in Minari's own dataset root
        from minari.storage.datasets_root_dir import get_dataset_path

        plain = Path(get_dataset_path()) / s
        return plain if plain.exists() else Path(get_dataset_path()) / NAMESPACE / s
    if not _ID_RE.match(p.name):
        raise DatasetError(
            f"dataset {s!r}: the directory name must be a Minari id NAME-vN (e.g. {p.name or 'demos'}-v0)"
        )
    return p.absolute()  # Minari joins relative data paths onto its root a second time


def minari_id(root: Path) -> tuple[Path, str]:
    """(Minari dataset root, dataset id) of a dataset directory: ``ROOT/NS/NAME-vN`` has the id ``NS/NAME-vN``
    when NS is a namespace folder (named `NAMESPACE`, or holding Minari's namespace_metadata.json), else the id is
    ``NAME-vN`` in its parent. Minari flags a dataset whose stored id differs from where it lies as misconfigured."""
    parent = root.parent
    ns = parent.name
    if ns and re.fullmatch(r"[-_\w]+", ns) and (ns == NAMESPACE or (parent / "namespace_metadata.json").exists()):
        return parent.parent, f"{ns}/{root.name}"
    return parent, root.name


def _store_id(data: Path, where: tuple[Path, str]) -> None:
    """Write the namespaced id into a new dataset's metadata (Minari's update_metadata refuses `dataset_id`), and
    mark its namespace folder as Minari's `create_namespace` does."""
    minari_parent, dataset_id = where
    if "/" not in dataset_id:
        return
    meta = _read_json(data / "metadata.json")
    meta["dataset_id"] = dataset_id
    _write_json_atomic(data / "metadata.json", meta)
    ns_file = minari_parent / dataset_id.split("/")[0] / "namespace_metadata.json"
    if not ns_file.exists():
        ns_file.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(ns_file, "{}")


def _data_dir(root: Path) -> Path:
    return root / "data"


@contextlib.contextmanager
def _minari_root(parent: Path) -> Iterator[None]:
    """Point Minari's dataset root at `parent` for the duration (it resolves dataset ids against it)."""
    old = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(parent)
    try:
        yield
    finally:
        if old is None:
            os.environ.pop("MINARI_DATASETS_PATH", None)
        else:
            os.environ["MINARI_DATASETS_PATH"] = old


# --- one episode in memory ---------------------------------------------------------------------------------------
@dataclass
class Episode:
    """One recorded episode: observations [L + 1, ...] (the last is the final one), actions [L] and the rest."""

    observations: dict[str, np.ndarray]
    actions: np.ndarray
    rewards: np.ndarray
    terminations: np.ndarray
    truncations: np.ndarray
    infos: dict[str, np.ndarray]
    seed: int | None = None
    options: dict[str, Any] = field(default_factory=dict)
    outcome: str = "timeout"

    @property
    def steps(self) -> int:
        return int(len(self.actions))


def _info_row(info: dict[str, Any]) -> dict[str, Any]:
    out = {}
    for k in INFO_KEYS:
        v = info[k]
        out[k] = ("running" if v is None else str(v)) if k == "outcome" else v
    return out


class EpisodeRecorder:
    """Collects one episode step by step (observations restricted to `keys`), then `finish` gives an `Episode`."""

    def __init__(
        self,
        keys: Sequence[str],
        obs: dict[str, np.ndarray],
        info: dict[str, Any],
        seed: int | None = None,
        options: dict[str, Any] | None = None,
    ) -> None:
        self.keys = tuple(keys)
        self.seed = seed
        self.options = dict(options or {})
        self.obs: list[dict[str, np.ndarray]] = [{k: np.array(obs[k]) for k in self.keys}]
        self.infos: list[dict[str, Any]] = [_info_row(info)]
        self.actions: list[int] = []
        self.rewards: list[float] = []
        self.terms: list[bool] = []
        self.truncs: list[bool] = []

    @property
    def steps(self) -> int:
        return len(self.actions)

    def add(
        self,
        action: int,
        obs: dict[str, np.ndarray],
        reward: float,
        terminated: bool,
        truncated: bool,
        info: dict[str, Any],
    ) -> None:
        self.actions.append(int(action))
        self.obs.append({k: np.array(obs[k]) for k in self.keys})
        self.rewards.append(float(reward))
        self.terms.append(bool(terminated))
        self.truncs.append(bool(truncated))
        self.infos.append(_info_row(info))

    def finish(self, outcome: str | None = None) -> Episode:
        """The episode so far; `outcome` names how it was left (quit, restarted, skipped) when the env has not
        ended it: its last step is then marked truncated."""
        if outcome is not None and outcome not in OUTCOMES:
            raise ValueError(f"outcome must be one of {OUTCOMES}, got {outcome!r}")
        truncs = list(self.truncs)
        ended = bool(self.terms and (self.terms[-1] or self.truncs[-1]))
        if not ended:
            if outcome is None:
                raise ValueError("the episode has not ended: give the outcome (quit, restarted or skipped)")
            if truncs:
                truncs[-1] = True
        else:
            outcome = self.infos[-1]["outcome"]
        obs = {k: np.stack([o[k] for o in self.obs]) for k in self.keys}
        infos: dict[str, np.ndarray] = {}
        for k, dt in INFO_KEYS.items():
            col = [row[k] for row in self.infos]
            infos[k] = np.array(col, dtype=object if dt is str else dt)
        return Episode(
            obs,
            np.array(self.actions, np.int64),
            np.array(self.rewards, np.float32),
            np.array(self.terms, np.bool_),
            np.array(truncs, np.bool_),
            infos,
            self.seed,
            dict(self.options),
            str(outcome),
        )


def _to_buffer(ep: Episode):
    from minari.data_collector import EpisodeBuffer

    infos: dict[str, Any] = {}
    for k, dt in INFO_KEYS.items():
        if dt is str:
            infos[k] = [str(x) for x in ep.infos[k]]
        else:  # Minari's Arrow decoder cannot read back 1-D numpy columns (empty shape tag): scalars go as lists
            v = np.asarray(ep.infos[k], dtype=dt)
            infos[k] = v if v.ndim > 1 else v.tolist()
    return EpisodeBuffer(
        seed=ep.seed,
        options=_jsonable(ep.options),
        observations=ep.observations,
        actions=np.asarray(ep.actions, np.int64),
        rewards=list(map(float, ep.rewards)),
        terminations=list(map(bool, ep.terminations)),
        truncations=list(map(bool, ep.truncations)),
        infos=infos,
    )


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    return x


# --- writing -----------------------------------------------------------------------------------------------------
def firenav_metadata(
    *,
    producer: str,
    scenario: str,
    plan_sha256: str,
    sensors: Sequence[str],
    env_kwargs: dict[str, Any],
    cell_m: float,
    max_steps: int,
    plan_text: str = "",
    extra: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The `firenav` block of a dataset's metadata (the plan's text too, so episodes can be replayed anywhere)."""
    import firenav

    meta = {
        "format": FORMAT,
        "firenav_version": firenav.__version__,
        "producer": str(producer),
        "scenario": str(scenario),
        "plan_sha256": str(plan_sha256),
        "sensors": list(sensors),
        "env_kwargs": _jsonable(dict(env_kwargs)),
        "cell_m": float(cell_m),
        "max_steps": int(max_steps),
        "plan_text": str(plan_text),
        "reward": "env default (the paper's sparse reward, no shaping)",
    }
    if extra:
        meta.update(_jsonable(extra))
    return meta


class DemoWriter:
    """Appends episodes to a dataset, each one written the moment it is handed over (`append`).

    A new dataset is created with the given spaces and metadata; an existing one is opened for appending when its
    observation space and its `firenav` metadata (plan, sensors, env arguments) match, else DatasetError.
    """

    def __init__(
        self,
        dataset: str | os.PathLike[str],
        observation_space: spaces.Dict,
        meta: dict[str, Any],
        description: str = "",
        final_root: Path | None = None,
    ) -> None:
        import minari
        from minari.dataset.minari_storage import MinariStorage

        self.root = dataset_root(dataset)
        self.meta = meta
        data = _data_dir(self.root)
        if (data / "metadata.json").exists():
            info = validate(self.root, deep=False)
            have = info["firenav"]
            for key in ("plan_sha256", "sensors", "env_kwargs", "max_steps"):
                if have.get(key) != meta.get(key):
                    raise DatasetError(
                        f"{data / 'metadata.json'}: cannot append, its {key} is {have.get(key)!r}, "
                        f"this session's is {meta.get(key)!r}"
                    )
            if info["observation_space"] != observation_space:
                raise DatasetError(f"{data / 'metadata.json'}: cannot append, observation spaces differ")
            self.storage = MinariStorage.read(data)
        else:
            if self.root.exists() and any(self.root.iterdir()):
                raise DatasetError(f"dataset {self.root}: exists and is not a Minari dataset (no data/metadata.json)")
            self.root.parent.mkdir(parents=True, exist_ok=True)
            if self.root.exists():
                self.root.rmdir()
            with _minari_root(self.root.parent), warnings.catch_warnings():
                warnings.simplefilter("ignore")  # Minari warns about every optional field (eval_env, email, ...)
                ds = minari.create_dataset_from_buffers(
                    self.root.name,
                    [],
                    env=None,
                    observation_space=observation_space,
                    action_space=spaces.Discrete(5),
                    algorithm_name=str(meta["producer"]),
                    author=f"firenav {meta['firenav_version']}",
                    description=description or f"firenav demonstrations by {meta['producer']} on {meta['scenario']}",
                    data_format="arrow",
                    jpeg_encoding=False,
                )
            self.storage = ds.storage
            self.storage.update_metadata({"firenav": meta})
            # the id follows where the dataset finally lies (a staging folder is renamed into place)
            _store_id(_data_dir(self.root), minari_id(final_root or self.root))
        # Minari recomputes `dataset_size` after every episode by walking every file of the dataset (twice per
        # episode: 29 of 43 ms per append at 100 episodes, measured); the writer keeps a running total instead
        self._bytes = sum(f.stat().st_size for f in self.storage.data_path.glob("**/*") if f.is_file())
        self.storage.get_size = self._size  # type: ignore[method-assign]

    @property
    def total_episodes(self) -> int:
        return int(self.storage.total_episodes)

    def append(self, ep: Episode) -> int:
        """Write one episode (its Arrow file, then the metadata); returns its index."""
        if ep.steps == 0:
            raise ValueError("an episode needs at least one step")
        idx = self.total_episodes
        # firenav's episode fields go into the episode's metadata file first (Minari keeps the keys it finds there
        # and adds its own); through update_episode_metadata they would cost another walk over the whole dataset
        ep_dir = self.storage.data_path / str(idx)
        ep_dir.mkdir(parents=True, exist_ok=True)
        _write_json_atomic(ep_dir / "metadata.json", {"outcome": ep.outcome, "producer": self.meta["producer"]})
        self._new_dir = ep_dir
        self.storage.update_episodes([_to_buffer(ep)])
        self._new_dir = None
        self._bytes += getattr(self, "_pending", 0)
        self._pending = 0
        return idx

    def _size(self) -> float:
        """Dataset size in MB as Minari reports it, from the running total plus the episode being written."""
        extra = 0
        d = getattr(self, "_new_dir", None)
        if d is not None:
            extra = sum(f.stat().st_size for f in d.iterdir() if f.is_file())
            self._pending = extra
        return float(np.round((self._bytes + extra) / 1e6, 1))


def _write_json_atomic(path: Path, obj: Any) -> None:
    atomic_write_text(path, json.dumps(obj))  # its temporary name starts with a dot: Arrow's reader skips it


# --- reading and validation ------------------------------------------------------------------------------------
def _read_json(path: Path) -> Any:
    try:
        with open(path, encoding="utf-8") as f:
            return json.load(f)
    except FileNotFoundError:
        raise DatasetError(f"{path}: missing") from None
    except (OSError, ValueError) as exc:
        raise DatasetError(f"{path}: unreadable or truncated ({exc})") from None


def validate(dataset: str | os.PathLike[str], deep: bool = True) -> dict[str, Any]:
    """Check a dataset's files; returns {'metadata', 'firenav', 'observation_space', 'episodes': [metadata...]}.

    Always: the dataset and episode metadata parse, episode counts and step totals agree, every episode's Arrow
    file is present. With deep=True, every Arrow file is also opened and its row count checked (a truncated or
    corrupt file is named). DatasetError names the first bad file."""
    from minari.serialization import deserialize_space

    root = dataset_root(dataset)
    data = _data_dir(root)
    meta = _read_json(data / "metadata.json")
    if not isinstance(meta, dict) or "firenav" not in meta:
        raise DatasetError(f"{data / 'metadata.json'}: not a firenav demonstration dataset (no 'firenav' metadata)")
    if meta.get("data_format") != "arrow":
        raise DatasetError(f"{data / 'metadata.json'}: data_format {meta.get('data_format')!r}, firenav reads 'arrow'")
    try:
        obs_space = deserialize_space(meta["observation_space"])
    except Exception as exc:  # noqa: BLE001 - any parse failure of the stored space means a corrupt file
        raise DatasetError(f"{data / 'metadata.json'}: bad observation_space ({exc})") from None
    n = int(meta.get("total_episodes", -1))
    if n < 0:
        raise DatasetError(f"{data / 'metadata.json'}: no total_episodes")
    eps = []
    steps = 0
    for i in range(n):
        ep_dir = data / str(i)
        em = _read_json(ep_dir / "metadata.json")
        files = sorted(ep_dir.glob("*.arrow"))
        if not files:
            raise DatasetError(f"{ep_dir}: episode {i} has no Arrow file")
        if deep:
            _check_arrow(files, int(em.get("total_steps", -1)) + 1)
        steps += int(em.get("total_steps", 0))
        eps.append(em)
    if steps != int(meta.get("total_steps", -1)):
        raise DatasetError(
            f"{data / 'metadata.json'}: total_steps {meta.get('total_steps')} but the episodes hold {steps}"
        )
    return {"metadata": meta, "firenav": meta["firenav"], "observation_space": obs_space, "episodes": eps, "root": root}


def _check_arrow(files: list[Path], rows: int) -> None:
    import pyarrow as pa

    got = 0
    for f in files:
        try:  # memory-mapped: the footer and batch headers are read, the data is not copied
            with pa.memory_map(str(f)) as src:
                reader = pa.ipc.open_file(src)
                got += sum(reader.get_batch(i).num_rows for i in range(reader.num_record_batches))
        except (OSError, pa.ArrowException) as exc:
            raise DatasetError(f"{f}: truncated or corrupt Arrow file ({exc})") from None
    if got != rows:
        raise DatasetError(f"{files[0]}: {got} rows, its metadata says {rows} (observations = steps + 1)")


def open_dataset(dataset: str | os.PathLike[str]):
    """The `minari.MinariDataset` of a validated dataset."""
    from minari import MinariDataset

    info = validate(dataset, deep=False)
    return MinariDataset(_data_dir(info["root"]))


def load_episodes(dataset: str | os.PathLike[str], indices: Sequence[int] | None = None) -> list[Episode]:
    """Every episode (or those at `indices`) fully in memory, after validating all files; DatasetError names the
    first bad one (nothing is returned half-loaded).

    Episodes are read column by column from their Arrow files (`_read_arrow_episode`), the layout Minari's Arrow
    storage writes; Minari's own decoder (`MinariDataset.iterate_episodes`) stacks every step's value one by one
    and took 1.2-2.3 s for 100 400-step episodes on the busy machine, most of it in the per-step infos. Tests
    check both give the same arrays."""
    info = validate(dataset, deep=True)
    root = info["root"]
    idx = list(range(len(info["episodes"]))) if indices is None else [int(i) for i in indices]
    for i in idx:
        if not 0 <= i < len(info["episodes"]):
            raise DatasetError(f"dataset {root}: no episode {i} (it has {len(info['episodes'])})")
    space = info["observation_space"]
    out = []
    for i in idx:
        where = _data_dir(root) / str(i)
        em = info["episodes"][i]
        try:
            obs, actions, rewards, terms, truncs, raw_infos = _read_arrow_episode(sorted(where.glob("*.arrow")), space)
        except DatasetError:
            raise
        except Exception as exc:  # noqa: BLE001 - Arrow / decoding failures of a damaged file
            raise DatasetError(f"{where}: cannot decode the episode ({type(exc).__name__}: {exc})") from None
        missing = [k for k in INFO_KEYS if k not in raw_infos]
        if missing:
            raise DatasetError(f"{where}: episode infos lack {', '.join(missing)}")
        infos = {k: np.asarray(raw_infos[k], dtype=object if dt is str else dt) for k, dt in INFO_KEYS.items()}
        ep = Episode(
            obs,
            actions,
            rewards,
            terms,
            truncs,
            infos,
            em.get("seed"),
            dict(em.get("options") or {}),
            str(em.get("outcome", "")),
        )
        _check_episode(ep, where)
        out.append(ep)
    return out


def _fixed_list(arr: Any, shape: tuple[int, ...]) -> np.ndarray:
    """A FixedSizeList Arrow column as one numpy array [rows, *shape] (no per-row Python objects)."""
    import pyarrow as pa

    if isinstance(arr, pa.ChunkedArray):
        arr = arr.combine_chunks()
    return arr.flatten().to_numpy(zero_copy_only=False).reshape(len(arr), *shape)


def _read_arrow_episode(files: list[Path], space: spaces.Dict):
    """(observations, actions, rewards, terminations, truncations, infos) of one episode's Arrow files, decoded
    as Minari's Arrow storage encodes them: a struct of fixed-size lists per observation key, actions, rewards and
    flags padded by one row to the observations' length, infos as a struct of columns (fixed-size lists carry a
    'shape' field tag)."""
    import pyarrow as pa

    tables = []
    for f in files:
        with pa.memory_map(str(f)) as src:
            tables.append(pa.ipc.open_file(src).read_all())
    t = pa.concat_tables(tables) if len(tables) > 1 else tables[0]
    o = t.column("observations").combine_chunks()
    obs = {}
    for k, sub in space.spaces.items():
        if not isinstance(sub, spaces.Box):
            raise DatasetError(f"{files[0]}: observation {k!r} is a {type(sub).__name__}; firenav reads Box entries")
        obs[k] = _fixed_list(o.field(k), sub.shape).astype(sub.dtype, copy=False)
    actions = t.column("actions").to_numpy()[:-1].astype(np.int64)
    rewards = t.column("rewards").to_numpy()[:-1].astype(np.float32)
    terms = t.column("terminations").to_numpy()[:-1].astype(np.bool_)
    truncs = t.column("truncations").to_numpy()[:-1].astype(np.bool_)
    infos: dict[str, Any] = {}
    if "infos" in t.column_names:
        col = t.column("infos").combine_chunks()
        for j, fld in enumerate(col.type):
            v = col.field(j)
            if pa.types.is_fixed_size_list(fld.type):
                tag = (fld.metadata or {}).get(b"shape", b"")
                shape = tuple(int(d) for d in tag.split(b",") if d) or (fld.type.list_size,)
                infos[fld.name] = _fixed_list(v, shape)
            elif pa.types.is_string(fld.type) or pa.types.is_large_string(fld.type):
                infos[fld.name] = v.to_pylist()
            else:
                infos[fld.name] = v.to_numpy(zero_copy_only=False)
    return obs, actions, rewards, terms, truncs, infos


def _check_episode(ep: Episode, where: Path) -> None:
    L = ep.steps
    if L < 1:
        raise DatasetError(f"{where}: empty episode")
    for k, v in ep.observations.items():
        if len(v) != L + 1:
            raise DatasetError(f"{where}: observation {k!r} has {len(v)} rows for {L} steps (want steps + 1)")
    if ep.actions.min() < 0 or ep.actions.max() > 4:
        raise DatasetError(f"{where}: actions outside 0..4")
    if not (ep.terminations[-1] or ep.truncations[-1]) or (ep.terminations[:-1] | ep.truncations[:-1]).any():
        raise DatasetError(f"{where}: the episode must end (terminated or truncated) at its last step and only there")


# --- summaries, merge, split -----------------------------------------------------------------------------------
def summary(dataset: str | os.PathLike[str]) -> dict[str, Any]:
    """Counts, outcomes, success rate and steps of a dataset (from its metadata; files checked)."""
    info = validate(dataset, deep=True)
    eps = info["episodes"]
    outcomes: dict[str, int] = {}
    for e in eps:
        outcomes[str(e.get("outcome"))] = outcomes.get(str(e.get("outcome")), 0) + 1
    steps = [int(e["total_steps"]) for e in eps]
    fm = info["firenav"]
    return {
        "dataset": str(info["root"]),
        "dataset_id": info["metadata"].get("dataset_id"),
        "producer": fm.get("producer"),
        "scenario": fm.get("scenario"),
        "sensors": fm.get("sensors"),
        "episodes": len(eps),
        "steps": int(sum(steps)),
        "success_rate": (outcomes.get("success", 0) / len(eps)) if eps else 0.0,
        "mean_steps": float(np.mean(steps)) if steps else 0.0,
        "outcomes": outcomes,
        "plan_sha256": fm.get("plan_sha256"),
        "firenav_version": fm.get("firenav_version"),
    }


def _space_diff(want: spaces.Dict, have: spaces.Dict) -> tuple[list[str], list[str]]:
    missing = sorted(set(want.spaces) - set(have.spaces))
    different = sorted(k for k in set(want.spaces) & set(have.spaces) if want[k] != have[k])
    return missing, different


def merge(sources: Sequence[str | os.PathLike[str]], out: str | os.PathLike[str]) -> dict[str, Any]:
    """Concatenate datasets with the same plan, sensors, env arguments and spaces into a new dataset `out`
    (written under a temporary name, then renamed: a failed merge leaves nothing)."""
    if not sources:
        raise DatasetError("merge: give at least one dataset")
    infos = [validate(s, deep=True) for s in sources]
    first = infos[0]
    for s, inf in zip(sources[1:], infos[1:], strict=True):
        for key in ("plan_sha256", "sensors", "env_kwargs", "max_steps"):
            if inf["firenav"].get(key) != first["firenav"].get(key):
                raise DatasetError(
                    f"merge: {s} has {key} {inf['firenav'].get(key)!r}, {sources[0]} has {first['firenav'].get(key)!r}"
                )
        if inf["observation_space"] != first["observation_space"]:
            missing, diff = _space_diff(first["observation_space"], inf["observation_space"])
            raise DatasetError(f"merge: {s}'s observation space differs (missing {missing}, different {diff})")
    producers = sorted({str(i["firenav"].get("producer")) for i in infos})
    meta = dict(first["firenav"], producer="+".join(producers), merged_from=[str(i["root"]) for i in infos])
    return _write_new(out, first["observation_space"], meta, ((ep, s) for s in sources for ep in load_episodes(s)))


def split(
    source: str | os.PathLike[str], outs: Sequence[str | os.PathLike[str]], fractions: Sequence[float], seed: int = 0
) -> list[dict[str, Any]]:
    """Shuffle a dataset's episodes with `seed` and cut them into len(outs) new datasets by `fractions`."""
    if len(outs) != len(fractions) or len(outs) < 2:
        raise DatasetError("split: give as many fractions as outputs (at least two)")
    if any(f <= 0 for f in fractions):
        raise DatasetError(f"split: fractions must be > 0, got {list(fractions)}")
    info = validate(source, deep=True)
    n = len(info["episodes"])
    order = np.random.default_rng(seed).permutation(n)
    w = np.asarray(fractions, np.float64) / float(np.sum(fractions))
    cuts = np.rint(np.cumsum(w) * n).astype(int)
    parts = np.split(order, cuts[:-1])
    episodes = load_episodes(source)
    res = []
    for out, part in zip(outs, parts, strict=True):
        if len(part) == 0:
            raise DatasetError(f"split: {out} would get no episode ({n} episodes, fractions {list(fractions)})")
        meta = dict(
            info["firenav"],
            split_from=str(info["root"]),
            split_seed=int(seed),
            split_episodes=[int(i) for i in sorted(part)],
        )
        res.append(_write_new(out, info["observation_space"], meta, ((episodes[i], source) for i in sorted(part))))
    return res


def _write_new(out: str | os.PathLike[str], obs_space: spaces.Dict, meta: dict[str, Any], episodes) -> dict[str, Any]:
    root = dataset_root(out)
    if root.exists():
        raise DatasetError(f"{root}: exists (choose a new output dataset)")
    tmp = root.parent / f".{root.name}.tmp-{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    try:
        w = _TmpWriter(tmp, root, obs_space, meta)
        for ep, _src in episodes:
            w.append(ep)
        w.finalise()
        os.replace(tmp, root)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return summary(root)


class _TmpWriter(DemoWriter):
    """A DemoWriter into a temporary directory whose Minari id is the final name."""

    def __init__(self, tmp: Path, final_root: Path, obs_space: spaces.Dict, meta: dict[str, Any]) -> None:
        stage = tmp / final_root.name
        super().__init__(stage, obs_space, meta, final_root=final_root)
        self._tmp, self._stage = tmp, stage

    def finalise(self) -> None:
        # move the dataset out of its staging folder so `tmp` itself is the dataset root
        for child in list(self._stage.iterdir()):
            os.replace(child, self._tmp / child.name)
        self._stage.rmdir()


# --- training from datasets ------------------------------------------------------------------------------------
def check_spaces(dataset: str, have: spaces.Dict, want: spaces.Dict, keys: Sequence[str]) -> None:
    """DatasetError naming the keys the training config reads that the dataset lacks or stores differently."""
    missing = [k for k in keys if k not in have.spaces]
    different = [k for k in keys if k in have.spaces and have[k] != want[k]]
    if missing or different:
        parts = []
        if missing:
            parts.append(f"missing {', '.join(missing)}")
        if different:
            parts.append("different " + ", ".join(f"{k} (dataset {have[k]}, training {want[k]})" for k in different))
        raise DatasetError(
            f"dataset {dataset}: observation space does not match the training config: "
            f"{'; '.join(parts)} (the dataset holds {', '.join(sorted(have.spaces))})"
        )


def shaped_rewards(ep: Episode, shaping: dict[str, float], cell_m: float) -> np.ndarray:
    """The episode's rewards with the env's shaping terms added, recomputed from the stored infos exactly as the
    step kernel computes them (bump and step cost, potential-based progress on the geodesic distance, near-fire
    penalty, heat-dose cost), so demonstrations match the shaped reward of the training envs."""
    bad = sorted(set(shaping) - set(SHAPING_KEYS))
    if bad:
        raise DatasetError(f"cannot recompute shaping term(s) {', '.join(bad)} from recorded infos")
    r = ep.rewards.astype(np.float64).copy()
    inf = ep.infos
    step_cost = float(shaping.get("step_cost", 0.0))
    bump = float(shaping.get("bump_cost", 0.0))
    prog = float(shaping.get("progress_coef", 0.0))
    near = float(shaping.get("near_fire_coef", 0.0))
    radius = float(shaping.get("near_fire_radius", 2.0))
    dose = float(shaping.get("heat_dose_coef", 0.0))
    bumps = np.diff(inf["bumps"].astype(np.int64))
    r -= bump * bumps + step_cost
    d = inf["distance_to_target"].astype(np.float64)
    ok = (d[:-1] >= 0) & (d[1:] >= 0)
    r += np.where(ok, prog * (d[:-1] - d[1:]), 0.0)
    fd = inf["fire_distance"].astype(np.float64)[1:] / float(cell_m)
    r -= np.where(fd < radius, near * (radius - fd) / radius, 0.0)
    r -= dose * np.diff(inf["heat_dose"].astype(np.float64))
    return r.astype(np.float32)
