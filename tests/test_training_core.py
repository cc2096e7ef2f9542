"""The training core's shared parts on their own (no env, no network): the metrics log's resume cuts, the
learner configs' shared JSON round trip and checks, and the snapshot's env-state decoding."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from firenav.agents.dqn.config import DQNConfig, fast_config
from firenav.agents.dqn.config import preset as dqn_preset
from firenav.training.checkpoint import env_state_from_parts
from firenav.training.config import PPOConfig, tiny_config
from firenav.training.config import preset as ppo_preset
from firenav.training.logger import MetricsLogger


def _rows(path) -> list[list[str]]:
    with open(path, newline="") as f:
        return list(csv.reader(f))


def test_metrics_logger_resume_by_frames_keeps_rows_up_to_the_snapshot(tmp_path):
    cols = ("frames", "loss", "eval_success")
    log = MetricsLogger(str(tmp_path), cols, float_format=None)
    for f, loss in ((10, 0.1234567), (20, 0.5), (30, 1e-05)):
        log.write({"frames": f, "loss": loss, "eval_success": ""})
    log.close()
    rows = _rows(tmp_path / "metrics.csv")
    assert rows[0] == list(cols)
    assert rows[1] == ["10", "0.1234567", ""]  # as Python prints it: the learner rounds its values itself
    assert rows[3] == ["30", "1e-05", ""]
    resumed = MetricsLogger(str(tmp_path), cols, resume_frames=20, float_format=None)
    assert resumed.rows == 2 and [r[0] for r in _rows(tmp_path / "metrics.csv")[1:]] == ["10", "20"]
    resumed.write({"frames": 30, "loss": 0.25})
    resumed.close()
    assert _rows(tmp_path / "metrics.csv")[-1] == ["30", "0.25", ""]


def test_metrics_logger_default_format_and_bad_columns(tmp_path):
    log = MetricsLogger(str(tmp_path), ("frames", "loss"))
    log.write({"frames": 1, "loss": 0.123456789})
    with pytest.raises(ValueError, match="unknown metric"):
        log.write({"frames": 2, "los": 1.0})
    log.close()
    assert _rows(tmp_path / "metrics.csv")[1] == ["1", "0.123457"]
    with pytest.raises(ValueError, match="header differs"):
        MetricsLogger(str(tmp_path), ("frames", "other"), resume_rows=1)


@pytest.mark.parametrize(
    ("cls", "make", "algo"), [(DQNConfig, fast_config, None), (PPOConfig, tiny_config, "ppo")], ids=["dqn", "ppo"]
)
def test_learner_configs_share_their_json_round_trip(cls, make, algo):
    cfg = make(seed=7, coverage=[0.2, 0.3])
    assert cfg.coverage == (0.2, 0.3)
    d = json.loads(cfg.to_json())
    assert d.get("algo") == algo
    assert cls.from_dict(d) == cfg
    assert cfg.replace(seed=8).seed == 8 and cfg.seed == 7
    with pytest.raises(ValueError, match=f"unknown {cls.__name__} field\\(s\\) bogus"):
        cls.from_dict({**d, "bogus": 1})
    with pytest.raises(ValueError, match="coverage must be"):
        make(coverage=(0.5, 0.1))
    with pytest.raises(ValueError, match="train_episodes must be"):
        make(train_episodes="some")
    with pytest.raises(ValueError, match="num_envs must be >= 1, got 0"):
        make(num_envs=0)


def test_preset_lookup_names_the_known_presets():
    with pytest.raises(ValueError, match="unknown config 'nope'; known: paper, paper-plus, fast, camera"):
        dqn_preset("nope")
    with pytest.raises(ValueError, match="unknown PPO config 'nope'; known: rl-residual"):
        ppo_preset("nope")


class _Core:
    kind = np.zeros(3, np.int8)


class _Env:
    core = _Core()


def test_env_state_from_parts_leaves_out_kernel_scratch():
    z = {"core__pos": np.arange(3), "core___sb": np.zeros(2), "sensor__seen_fire__mem": np.ones(2), "first": np.ones(1)}
    meta = {"rng_states": [], "needs_reset": [False], "was_reset": True}
    st = env_state_from_parts(z, meta, _Env())
    assert set(st["core"]) == {"pos"}  # old DQN snapshots hold the core's scratch arrays too: never state
    assert set(st["sensors"]) == {"seen_fire"} and st["episode_pool"] is None
    assert st["kind"] is _Env.core.kind
