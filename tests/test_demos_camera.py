"""Demonstrations for the camera agent: datasets with the `camera` preset's sensors (64 x 64 thermal, pointgoal,
waypoint, vitals, seen_fire, seen_waypoint), recorded by `firenav play --keys` (human-style key log) and by
`firenav demos record`, fill the camera preset's demonstration memory through `firenav train --demos`; the
human-style dataset's actions are the key log's; a dataset with other sensors is refused with one clear error."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest
from gymnasium import spaces
from typer.testing import CliRunner

from firenav.agents.dqn.config import camera_config
from firenav.demos.dataset import DatasetError, DemoWriter, EpisodeRecorder, firenav_metadata, load_episodes
from firenav.demos.play import parse_keylog

CAMERA = camera_config().sensors
COMMON = ["--scenario", "tiny", "--coverage", "0.1,0.3", "--seed", "3"]
KEY_ACTION = {"up": 0, "w": 0, "down": 1, "s": 1, "left": 2, "a": 2, "right": 3, "d": 3, "space": 4}


def _tiny_camera(**kw):
    """The camera preset cut down to the tiny plan (a few frames, a few small updates)."""
    base = dict(
        scenario="tiny",
        num_envs=2,
        total_frames=64,
        learning_starts=32,
        train_every=16,
        batch_size=8,
        buffer_frames=400,
        pretrain_updates=3,
        eval_every=10**9,
        eval_episodes=2,
        eval_coverages=(0.1,),
        save_every=10**9,
        log_every=10**9,
        hidden=32,
    )
    base.update(kw)
    return camera_config(**base)


@pytest.fixture(scope="module")
def camera_datasets(tmp_path_factory):
    """(folder, key log, human-style dataset, expert dataset): 2 episodes each, on the same certified starts."""
    from firenav.cli import app

    d = tmp_path_factory.mktemp("camera_demos")
    cwd = os.getcwd()
    os.chdir(d)
    try:
        run = CliRunner().invoke
        res = run(app, ["demos", "keylog", "--episodes", "2", "--config", "camera", "--out", "k.txt", *COMMON])
        assert res.exit_code == 0, res.output
        res = run(app, ["play", "--keys", "k.txt", "--config", "camera", "--out", "./human-v0", *COMMON])
        assert res.exit_code == 0, res.output
        # play session seed 3 is protocol seed 103; episode k is level k mod 2, slot k div 2: slot 0 of each level
        res = run(
            app,
            [
                "demos",
                "record",
                "--agent",
                "fire-waypoint",
                "--config",
                "camera",
                "--scenario",
                "tiny",
                "--coverage",
                "0.1,0.3",
                "--episodes",
                "1",
                "--seed",
                "103",
                "--out",
                "./expert-v0",
            ],
        )
        assert res.exit_code == 0, res.output
    finally:
        os.chdir(cwd)
    return d, d / "k.txt", d / "human-v0", d / "expert-v0"


def test_camera_datasets_hold_the_camera_observations_on_the_same_starts(camera_datasets):
    _, _, human, expert = camera_datasets
    h, e = load_episodes(human), load_episodes(expert)
    assert len(h) == len(e) == 2
    for ep in h + e:
        assert set(ep.observations) == set(CAMERA)
        assert ep.observations["thermal"].shape == (ep.steps + 1, 64, 64)
        assert ep.observations["thermal"].dtype == np.uint8
    key = lambda ep: (tuple(ep.options["start"]), tuple(ep.options["target"]), ep.options["fire_seed"])  # noqa: E731
    assert sorted(map(key, h)) == sorted(map(key, e))


def test_human_style_actions_are_the_key_logs(camera_datasets):
    _, keylog, human, _ = camera_datasets
    per_episode: list[list[int]] = [[]]
    for k in parse_keylog(keylog):
        if k in ("n", "q"):
            per_episode.append([])
        else:
            per_episode[-1].append(KEY_ACTION[k])
    eps = load_episodes(human)
    assert [ep.actions.tolist() for ep in eps] == per_episode[: len(eps)]
    assert per_episode[len(eps) :] == [[]]  # nothing after the final quit
    outcomes = [ln.split()[2] for ln in keylog.read_text().splitlines() if ln.startswith("# ->")]
    assert [ep.outcome for ep in eps] == outcomes


def test_camera_datasets_fill_the_camera_demonstration_memory(camera_datasets, tmp_path):
    from firenav.cli import app
    from firenav.training.dqn import Trainer

    _, _, human, expert = camera_datasets
    eps = load_episodes(human) + load_episodes(expert)
    cfg = _tiny_camera(demo_datasets=(str(human), str(expert)))
    tr = Trainer(cfg, str(tmp_path / "run"), progress=False)
    total = sum(ep.steps for ep in eps)
    assert tr.demo is not None and tr.demo_stats["frames"] == total and tr.demo_stats["source"] == "datasets"
    assert tr.demo.action[:total, 0].tolist() == np.concatenate([ep.actions for ep in eps]).tolist()
    thermal = np.concatenate([ep.observations["thermal"][: ep.steps] for ep in eps])
    assert np.array_equal(tr.demo.obs["thermal"][:total, 0], thermal)  # uint8, bit for bit
    starts = np.cumsum([0] + [ep.steps for ep in eps[:-1]])
    assert np.flatnonzero(tr.demo.first[:total, 0]).tolist() == starts.tolist()
    assert tr.demo.valid_range() == (0, total)
    tr._pretrain()
    assert tr.pretrained == 3
    # the CLI path: firenav train --config camera --demos A,B
    res = CliRunner().invoke(
        app,
        [
            "train",
            "--config",
            "camera",
            "--scenario",
            "tiny",
            "--frames",
            "64",
            "--demos",
            f"{human},{expert}",
            "--num-envs",
            "2",
            *[
                f"--set={kv}"
                for kv in ("pretrain_updates=2", "learning_starts=32", "batch_size=8", "buffer_frames=400")
            ],
            *[f"--set={kv}" for kv in ("eval_episodes=2", "eval_coverages=[0.1]", "hidden=16")],
            "--no-progress",
            "--out",
            str(tmp_path / "cli"),
        ],
    )
    assert res.exit_code == 0, res.output
    meta = json.loads((tmp_path / "cli" / "config.json").read_text())
    assert meta["name"] == "camera" and meta["demo_datasets"] == [str(human), str(expert)]


def test_a_dataset_with_other_sensors_is_refused_clearly(tmp_path):
    from firenav.cli import app
    from firenav.env.fire_env import FireEnv
    from firenav.training.dqn import Trainer

    invoke = CliRunner().invoke
    log = tmp_path / "k.txt"
    log.write_text("up left up\nq\n", encoding="utf-8")
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:  # recorded with the fast preset's sensors
        res = invoke(app, ["play", "--keys", "k.txt", "--out", "./fast-v0", *COMMON])
        assert res.exit_code == 0, res.output
    finally:
        os.chdir(cwd)
    fast = tmp_path / "fast-v0"
    with pytest.raises(DatasetError, match=r"missing thermal, waypoint, vitals, seen_fire, seen_waypoint"):
        Trainer(_tiny_camera(demo_datasets=(str(fast),)), str(tmp_path / "run"), progress=False)
    assert not os.path.exists(tmp_path / "run" / "state")  # nothing half-built
    res = invoke(
        app,
        [
            "train",
            "--config",
            "camera",
            "--scenario",
            "tiny",
            "--num-envs",
            "2",
            "--demos",
            str(fast),
            "--out",
            str(tmp_path / "c"),
        ],
    )
    assert res.exit_code == 2 and "missing thermal" in res.output and "fast-v0" in res.output
    # the camera's sensors at another resolution: named as different, with both spaces
    env = FireEnv(plan="tiny", sensors=CAMERA, max_steps=60, camera_resolution=32)
    meta = firenav_metadata(
        producer="test",
        scenario="tiny",
        plan_sha256="x",
        sensors=CAMERA,
        env_kwargs={"camera_resolution": 32},
        cell_m=env.building.cell_m,
        max_steps=60,
        plan_text=env.building.to_text(),
    )
    w = DemoWriter(tmp_path / "small-v0", spaces.Dict({k: env.observation_space[k] for k in CAMERA}), meta)
    obs, info = env.reset(seed=1, options={"coverage": 0.1})
    rec = EpisodeRecorder(CAMERA, obs, info, seed=1, options={})
    for a in (0, 2, 0, 3):
        obs, r, term, trunc, info = env.step(a)
        rec.add(a, obs, r, term, trunc, info)
        if term or trunc:
            break
    w.append(rec.finish("quit"))
    with pytest.raises(DatasetError, match=r"different thermal \(dataset Box\(0, 255, \(32, 32\)"):
        Trainer(_tiny_camera(demo_datasets=(str(tmp_path / "small-v0"),)), str(tmp_path / "run2"), progress=False)
