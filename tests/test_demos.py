"""Demonstrations: Minari round trips, headless play from key logs, quitting and crashing midway, refusing
mismatched and corrupt datasets, merge / split, shaping recomputed from infos, and training from datasets."""

from __future__ import annotations

import json
import os

import networkx as nx
import numpy as np
import pytest
from gymnasium import spaces
from typer.testing import CliRunner

from firenav.demos.dataset import (
    DatasetError,
    DemoWriter,
    EpisodeRecorder,
    demo_memory,
    firenav_metadata,
    load_episodes,
    merge,
    shaped_rewards,
    split,
    summary,
    validate,
)
from firenav.demos.play import EpisodeSource, KeyLogError, PlaySession, keylog_events, open_display, parse_keylog, run
from firenav.demos.record import record_agent
from firenav.env.fire_env import FireEnv
from firenav.env.kernels import DC, DR
from firenav.world.builtin import tiny_building
from firenav.world.cells import CellKind

SENSORS = ("local_map", "pointgoal", "fire_waypoint")


def _writer(path, env, keys=SENSORS, producer="test"):
    b = env.building
    meta = firenav_metadata(
        producer=producer,
        scenario="tiny",
        plan_sha256="x",
        sensors=keys,
        env_kwargs={},
        cell_m=b.cell_m,
        max_steps=int(env.config.max_steps),
        plan_text=b.to_text(),
    )
    return DemoWriter(path, spaces.Dict({k: env.observation_space[k] for k in keys}), meta)


def _random_episode(env, seed, rng, keys=SENSORS, max_len=None):
    obs, info = env.reset(seed=seed, options={"coverage": 0.3})
    sp = env.spec_episode
    rec = EpisodeRecorder(
        keys,
        obs,
        info,
        seed=seed,
        options={
            "start": list(sp.start),
            "target": list(sp.target),
            "heading": sp.heading,
            "fire_seed": sp.seed,
            "coverage": sp.coverage,
        },
    )
    while True:
        a = int(rng.integers(5))
        obs, r, term, trunc, info = env.step(a)
        rec.add(a, obs, r, term, trunc, info)
        if term or trunc:
            return rec.finish()
        if max_len is not None and rec.steps >= max_len:
            return rec.finish("quit")


@pytest.fixture(scope="module")
def tiny_env():
    return FireEnv(plan="tiny", sensors=SENSORS, max_steps=40)


# --- round trip through Minari -----------------------------------------------------------------------------------
def test_round_trip_through_minari_load_dataset(tmp_path, tiny_env, monkeypatch):
    rng = np.random.default_rng(0)
    w = _writer(tmp_path / "rt-v0", tiny_env)
    eps = [_random_episode(tiny_env, s, rng) for s in (3, 4, 5)] + [_random_episode(tiny_env, 6, rng, max_len=5)]
    for e in eps:
        w.append(e)
    import minari

    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    ds = minari.load_dataset("rt-v0")
    assert ds.total_episodes == 4 and ds.total_steps == sum(e.steps for e in eps)
    for want, got in zip(eps, ds.iterate_episodes(), strict=True):
        assert np.array_equal(got.actions, want.actions)
        for k in SENSORS:  # bit for bit: no JPEG, no float conversion
            assert got.observations[k].dtype == want.observations[k].dtype
            assert np.array_equal(got.observations[k], want.observations[k])
        assert np.array_equal(got.rewards, want.rewards)
        assert np.array_equal(got.infos["position"], want.infos["position"].astype(np.int32))
        assert list(got.infos["outcome"]) == list(want.infos["outcome"])
    meta = ds.storage.metadata["firenav"]
    assert meta["producer"] == "test" and meta["sensors"] == list(SENSORS) and meta["firenav_version"]
    # firenav's own (columnar) loader gives the same arrays as Minari's decoder, and episode metadata say how each
    # episode ended
    mine = load_episodes(tmp_path / "rt-v0")
    for m, got in zip(mine, ds.iterate_episodes(), strict=True):
        assert np.array_equal(m.actions, got.actions) and np.array_equal(m.rewards, got.rewards)
        for k in SENSORS:
            assert m.observations[k].dtype == got.observations[k].dtype
            assert np.array_equal(m.observations[k], got.observations[k])
        for k in ("position", "heading", "heat_dose", "fire_distance", "bumps", "steps", "distance_to_target"):
            assert np.array_equal(m.infos[k], np.asarray(got.infos[k]).astype(m.infos[k].dtype)), k
        assert list(m.infos["outcome"]) == list(got.infos["outcome"])
    assert [e.outcome for e in mine] == [e.outcome for e in eps] and mine[-1].outcome == "quit"
    assert mine[-1].truncations[-1] and not mine[-1].terminations.any() and mine[-1].steps == 5


def test_recorded_agent_replays_to_the_same_observations(tmp_path):
    res = record_agent(
        "oracle", str(tmp_path / "or-v0"), scenario="tiny", coverages=(0.1, 0.3), episodes=3, certified=True
    )
    assert res["episodes"] == 6 and res["total_in_dataset"] == 6
    info = validate(tmp_path / "or-v0")
    assert info["firenav"]["producer"] == "oracle" and info["firenav"]["sensors"] == list(SENSORS)
    assert info["firenav"]["knowledge"] == "future"
    env = FireEnv(plan="tiny", sensors=SENSORS)
    for ep in load_episodes(tmp_path / "or-v0"):
        assert ep.outcome == "success"  # certified episodes are solvable, and the oracle solves them
        opts = {k: tuple(v) if isinstance(v, list) else v for k, v in ep.options.items() if k != "protocol_slot"}
        obs, _ = env.reset(seed=ep.seed, options=opts)
        for t, a in enumerate(ep.actions):
            for k in SENSORS:
                assert np.array_equal(obs[k], ep.observations[k][t]), (k, t)
            obs, *_ = env.step(int(a))


# --- playing from key logs --------------------------------------------------------------------------------------
def _shortest_keys(building, start, heading, target) -> list[str]:
    """Arrow keys of a shortest walk (no jumps) by networkx on the (row, col, heading) graph of floor 0."""
    kind = building.kind[0]
    walk = ~np.isin(kind, [CellKind.WALL, CellKind.FURNITURE, CellKind.WINDOW])
    g = nx.DiGraph()
    H, W = kind.shape
    for r in range(H):
        for c in range(W):
            if not walk[r, c]:
                continue
            for h in range(4):
                g.add_edge((r, c, h), (r, c, (h - 1) % 4), key="left")
                g.add_edge((r, c, h), (r, c, (h + 1) % 4), key="right")
                for step, key in ((1, "up"), (-1, "down")):
                    r2, c2 = r + step * int(DR[h]), c + step * int(DC[h])
                    if 0 <= r2 < H and 0 <= c2 < W and walk[r2, c2]:
                        g.add_edge((r, c, h), (r2, c2, h), key=key)
    for h in range(4):
        g.add_edge((target[1], target[2], h), "goal", key=None)
    path = nx.shortest_path(g, (start[1], start[2], heading), "goal")
    return [g.edges[a, b]["key"] for a, b in zip(path[:-2], path[1:-1], strict=True)]


def _session(tmp_path, name="play-v0", coverage=(0.0,), seed=0):
    env = FireEnv(plan="tiny", sensors=SENSORS, max_steps=60)
    w = _writer(tmp_path / name, env, producer="human")
    source = EpisodeSource(env.building, coverage, seed, certified=True, max_steps=60)
    return PlaySession(env=env, writer=w, sensors=SENSORS, episodes=source), w


def test_keys_session_gives_the_expected_steps_and_outcome(tmp_path):
    open_display(headless=True)
    session, w = _session(tmp_path)
    sp = session.env.spec_episode
    keys = _shortest_keys(tiny_building(), sp.start, sp.heading, sp.target)
    assert len(keys) > 3
    log = tmp_path / "keys.txt"
    # WASD for the first half, arrows after; movement keys after the end are ignored; then a new episode, quit
    wasd = {"up": "w", "down": "s", "left": "a", "right": "d"}
    half = len(keys) // 2
    log.write_text(
        "# shortest walk\n" + " ".join(wasd[k] for k in keys[:half]) + "\n" + "\n".join(keys[half:]) + "\nup*3\nn\nq\n",
        encoding="utf-8",
    )
    run(session, keylog_events(parse_keylog(log)))
    assert not session.running
    eps = load_episodes(tmp_path / "play-v0")
    assert len(eps) == 1  # the second episode had no step: nothing to save
    ep = eps[0]
    assert ep.outcome == "success" and ep.steps == len(keys) and ep.terminations[-1]
    assert tuple(ep.infos["position"][-1]) == tuple(sp.target)
    code = {"up": 0, "down": 1, "left": 2, "right": 3}
    assert ep.actions.tolist() == [code[k] for k in keys]


def test_quit_midway_keeps_earlier_episodes_and_a_crash_loses_only_the_current_one(tmp_path):
    open_display(headless=True)
    session, w = _session(tmp_path)
    sp = session.env.spec_episode
    keys = _shortest_keys(tiny_building(), sp.start, sp.heading, sp.target)
    run(session, keylog_events(keys + ["n", "left", "left", "up", "q"]))
    eps = load_episodes(tmp_path / "play-v0")
    assert [e.outcome for e in eps] == ["success", "quit"]
    assert eps[1].steps == 3 and eps[1].truncations[-1] and not eps[1].terminations.any()
    assert eps[1].seed == session.episode_seed(1)
    # R restarts the same episode (saved as restarted), a crash mid-episode keeps what was saved before it
    session2, _ = _session(tmp_path, "crash-v0")
    session2.handle_command("turn_left")
    session2.handle_command("restart")
    for k in keys:
        session2.handle_command({"up": "forward", "down": "back", "left": "turn_left", "right": "turn_right"}[k])
    session2.handle_command("new")
    session2.handle_command("turn_left")  # ... and the process dies here, without quitting
    del session2
    eps = load_episodes(tmp_path / "crash-v0")
    assert [e.outcome for e in eps] == ["restarted", "success"] and eps[0].seed == eps[1].seed


def test_bad_key_log_names_file_line_and_column(tmp_path):
    log = tmp_path / "k.txt"
    log.write_text("up up\nleft jmp  # oops\n", encoding="utf-8")
    with pytest.raises(KeyLogError, match=r"k\.txt:2:6: unknown key 'jmp'"):
        parse_keylog(log)


def test_play_cli_headless_with_screenshot(tmp_path, monkeypatch):
    from firenav.cli import app

    monkeypatch.chdir(tmp_path)  # relative dataset paths work (a bare NAME-vN would be Minari's own root)

    log = tmp_path / "keys.txt"
    log.write_text("left up up right up\nq\n", encoding="utf-8")
    shot = tmp_path / "shot.png"
    res = CliRunner().invoke(
        app,
        [
            "play",
            "--scenario",
            "tiny",
            "--coverage",
            "0.2",
            "--keys",
            "keys.txt",
            "--out",
            "./cli-v0",
            "--screenshot",
            str(shot),
        ],
    )
    assert res.exit_code == 0, res.output
    out = json.loads(res.output.strip().splitlines()[-1])
    assert out["saved"] == 1 and out["outcomes"][0] in ("quit", "burnt", "success")
    import imageio.v3 as iio

    img = iio.imread(shot)
    assert img.ndim == 3 and img.shape[2] == 3 and img.shape[0] > 480 and img.std() > 5
    assert "Keys: arrows or W/A/S/D" in " ".join(CliRunner().invoke(app, ["play", "--help"]).output.split())
    res = CliRunner().invoke(app, ["demos", "show", str(tmp_path / "cli-v0"), "--strip", str(tmp_path / "s.png")])
    assert res.exit_code == 0, res.output
    assert os.path.isfile(tmp_path / "s.png")


# --- refusing bad datasets ---------------------------------------------------------------------------------------
def _small_dataset(tmp_path, tiny_env, name="d-v0", n=3, keys=SENSORS):
    rng = np.random.default_rng(1)
    w = _writer(tmp_path / name, tiny_env, keys)
    for s in range(n):
        w.append(_random_episode(tiny_env, 10 + s, rng, keys))
    return tmp_path / name


def test_truncated_and_corrupt_files_are_refused_by_name(tmp_path, tiny_env):
    root = _small_dataset(tmp_path, tiny_env)
    arrow = sorted((root / "data" / "1").glob("*.arrow"))[0]
    data = arrow.read_bytes()
    arrow.write_bytes(data[: len(data) // 2])
    with pytest.raises(DatasetError, match=str(arrow)):
        load_episodes(root)
    arrow.write_bytes(data)
    assert len(load_episodes(root)) == 3
    meta = root / "data" / "metadata.json"
    text = meta.read_text()
    meta.write_text(text[: len(text) // 2])
    with pytest.raises(DatasetError, match=r"metadata\.json: unreadable or truncated"):
        load_episodes(root)
    meta.write_text(text)
    (root / "data" / "2" / "metadata.json").unlink()
    with pytest.raises(DatasetError, match=r"2/metadata\.json: missing"):
        summary(root)
    with pytest.raises(DatasetError, match="NAME-vN"):
        validate(tmp_path / "no_version")


def _cfg(**kw):
    from firenav.agents.dqn.config import fast_config

    base = dict(
        scenario="tiny",
        coverage=(0.1, 0.3),
        max_steps=60,
        num_envs=4,
        total_frames=320,
        learning_starts=160,
        train_every=8,
        batch_size=16,
        buffer_frames=2000,
        eps_start=0.1,
        eps_frames=400,
        target_update_frames=160,
        eval_every=10**9,
        eval_episodes=4,
        eval_coverages=(0.1,),
        save_every=10**9,
        log_every=200,
        hidden=32,
        sensors=SENSORS,
        demo_expert="",
        demo_frames=0,
        pretrain_updates=30,
    )
    base.update(kw)
    return fast_config(**base)


def test_mismatched_observation_spaces_get_one_clear_error(tmp_path, tiny_env):
    from firenav.training.dqn import Trainer

    short = _small_dataset(
        tmp_path, FireEnv(plan="tiny", sensors=("local_map", "pointgoal")), "short-v0", keys=("local_map", "pointgoal")
    )
    with pytest.raises(DatasetError, match=r"missing fire_waypoint"):
        Trainer(_cfg(demo_datasets=(str(short),)), str(tmp_path / "run"), progress=False)
    assert not os.path.exists(tmp_path / "run" / "state")  # nothing was half-built
    wide = _small_dataset(tmp_path, FireEnv(plan="tiny", sensors=SENSORS, local_map_radius=3), "wide-v0")
    with pytest.raises(DatasetError, match=r"different local_map \(dataset Box"):
        Trainer(_cfg(demo_datasets=(str(wide),)), str(tmp_path / "run2"), progress=False)


# --- merge, split ------------------------------------------------------------------------------------------------
def test_merge_and_split(tmp_path, tiny_env):
    a = _small_dataset(tmp_path, tiny_env, "a-v0", 3)
    b = _small_dataset(tmp_path, tiny_env, "b-v0", 2)
    m = merge([a, b], tmp_path / "m-v0")
    assert m["episodes"] == 5 and m["steps"] == summary(a)["steps"] + summary(b)["steps"]
    ea, eb, em = load_episodes(a), load_episodes(b), load_episodes(tmp_path / "m-v0")
    assert all(np.array_equal(x.actions, y.actions) for x, y in zip(ea + eb, em, strict=True))
    parts = split(tmp_path / "m-v0", [tmp_path / "tr-v0", tmp_path / "va-v0"], [0.6, 0.4], seed=3)
    assert [p["episodes"] for p in parts] == [3, 2]
    got = sorted(tuple(e.actions) for p in ("tr-v0", "va-v0") for e in load_episodes(tmp_path / p))
    assert got == sorted(tuple(e.actions) for e in em)  # a partition of the episodes
    other = _small_dataset(
        tmp_path, FireEnv(plan="tiny", sensors=("local_map", "pointgoal")), "o-v0", keys=("local_map", "pointgoal")
    )
    with pytest.raises(DatasetError, match="sensors"):
        merge([a, other], tmp_path / "bad-v0")
    assert not (tmp_path / "bad-v0").exists()
    with pytest.raises(DatasetError, match="exists"):
        merge([a], tmp_path / "m-v0")


# --- rewards and the demonstration memory -------------------------------------------------------------------------
def test_shaped_rewards_recomputed_from_infos_match_the_env():
    shaping = {"progress_coef": 0.1, "step_cost": 0.01, "near_fire_coef": 0.05, "bump_cost": 0.02}
    sparse = FireEnv(plan="tiny", sensors=("pose",), max_steps=60)
    shaped = FireEnv(plan="tiny", sensors=("pose",), max_steps=60, **shaping)
    rng = np.random.default_rng(5)
    for seed in range(4):
        ep = _random_episode(sparse, seed, rng, keys=("pose",))
        shaped.reset(seed=seed, options={"coverage": 0.3})
        want = [shaped.step(int(a))[1] for a in ep.actions]
        got = shaped_rewards(ep, shaping, 1.0)
        assert np.allclose(got, want, atol=1e-5), (seed, np.abs(got - np.array(want)).max())


def test_training_fills_the_demonstration_memory_from_datasets(tmp_path):
    from firenav.training.dqn import Trainer

    ds = tmp_path / "fw-v0"
    record_agent("fire-waypoint", str(ds), scenario="tiny", coverages=(0.1, 0.3), episodes=4, certified=True)
    eps = load_episodes(ds)
    cfg = _cfg(demo_datasets=(str(ds),))
    tr = Trainer(cfg, str(tmp_path / "run"), progress=False)
    total = sum(e.steps for e in eps)
    assert tr.demo is not None and tr.demo.N == 1 and tr.demo_stats["frames"] == total
    assert tr.demo.action[:total, 0].tolist() == np.concatenate([e.actions for e in eps]).tolist()
    assert np.flatnonzero(tr.demo.first[:total, 0]).tolist() == np.cumsum([0] + [e.steps for e in eps[:-1]]).tolist()
    lo, hi = tr.demo.valid_range()
    assert (lo, hi) == (0, total)  # every recorded transition can be sampled, nothing else
    tr.run()
    assert tr.pretrained == 30 and tr.updates > 0
    # resume rebuilds the memory from the datasets and restores it exactly
    again = Trainer(cfg, str(tmp_path / "run"), resume=True, progress=False)
    assert np.array_equal(again.demo.obs["local_map"], tr.demo.obs["local_map"])
    # the CLI path: --demos A,B
    from firenav.cli import app

    res = CliRunner().invoke(
        app,
        [
            "train",
            "--scenario",
            "tiny",
            "--frames",
            "160",
            "--demos",
            f"{ds},{ds}",
            "--set",
            "num_envs=4",
            "--set",
            "pretrain_updates=5",
            "--set",
            "learning_starts=80",
            "--set",
            "eval_episodes=2",
            "--set",
            "eval_coverages=[0.1]",
            "--set",
            "hidden=16",
            "--set",
            "batch_size=8",
            "--set",
            "buffer_frames=800",
            "--no-progress",
            "--out",
            str(tmp_path / "cli"),
        ],
    )
    assert res.exit_code == 0, res.output
    meta = json.loads((tmp_path / "cli" / "config.json").read_text())
    assert meta["demo_datasets"] == [str(ds), str(ds)]
    res = CliRunner().invoke(
        app,
        [
            "train",
            "--scenario",
            "tiny",
            "--demos",
            str(tmp_path / "nope-v0"),
            "--out",
            str(tmp_path / "cli2"),
            "--no-progress",
        ],
    )
    assert res.exit_code == 2 and "nope-v0" in res.output


def test_demo_memory_refuses_before_building_anything(tmp_path, tiny_env):
    good = _small_dataset(tmp_path, tiny_env, "g-v0")
    bad = _small_dataset(tmp_path, tiny_env, "h-v0")
    f = sorted((bad / "data" / "0").glob("*.arrow"))[0]
    f.write_bytes(b"garbage")
    cfg = _cfg(demo_datasets=(str(good), str(bad)))
    with pytest.raises(DatasetError, match=str(f)):
        demo_memory(cfg.demo_datasets, cfg, tiny_env.observation_space, {}, lambda o: o)


def test_keylog_replays_through_play_to_the_same_outcomes(tmp_path, monkeypatch):
    from firenav.cli import app

    monkeypatch.chdir(tmp_path)
    common = ["--scenario", "tiny", "--coverage", "0.1,0.3", "--seed", "3"]
    res = CliRunner().invoke(app, ["demos", "keylog", "--episodes", "3", "--out", "k.txt", *common])
    assert res.exit_code == 0, res.output
    want = [ln.split()[2] for ln in (tmp_path / "k.txt").read_text().splitlines() if ln.startswith("# ->")]
    res = CliRunner().invoke(app, ["play", "--keys", "k.txt", "--out", "./k-v0", *common])
    assert res.exit_code == 0, res.output
    assert json.loads(res.output.strip().splitlines()[-1])["outcomes"] == want
    res = CliRunner().invoke(app, ["demos", "list", "."])
    assert res.exit_code == 0 and "k-v0: 3 episodes" in res.output and "by human on tiny" in res.output
    # appending a session with other sensors is refused, naming what differs
    res = CliRunner().invoke(app, ["play", "--keys", "k.txt", "--out", "./k-v0", "--sensors", "pose", *common])
    assert res.exit_code == 2 and "cannot append, its sensors" in res.output
