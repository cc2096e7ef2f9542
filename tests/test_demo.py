"""The main job's rule for its story episode, and its side-by-side video frames."""

from __future__ import annotations

import numpy as np
import pytest

from firenav.bench import demo as D
from firenav.bench import harness as H


def test_pick_episode_is_the_first_certified_episode_the_baseline_loses() -> None:
    proto, b = H.resolve(H.Protocol(scenario="tiny", coverages=(0.5,), episodes=6, max_steps=60))
    slot, spec, rec = D.pick_episode(b, proto, baseline="random-walk")
    assert not rec["success"] and rec["agent"] == "random-walk"
    runner = H.EpisodeRunner(proto, b)
    eps = H.protocol_episodes(b, proto)[0]
    slots = [s for s, _, _ in eps]
    k = slots.index(slot)
    assert eps[k][1] == spec
    for s, sp, info in eps[:k]:  # every earlier certified episode is one the baseline wins
        assert runner.run_task((0, s, sp, ("random-walk",), info))[0]["success"]


def test_side_by_side_frames_hold_the_last_frame_of_the_shorter_episode() -> None:
    proto, b = H.resolve(H.Protocol(scenario="tiny", coverages=(0.2,), episodes=2, max_steps=40))
    slot, spec, _ = H.protocol_episodes(b, proto)[0][0]
    rec_a, fa = D.play(proto, b, "astar", slot, spec, scale=4)
    rec_b, fb = D.play(proto, b, "oracle", slot, spec, scale=4)
    frames = D.side_by_side([("astar", rec_a, fa), ("oracle", rec_b, fb)], b.num_floors, int(b.width), 4)
    assert len(frames) == max(len(fa), len(fb)) and len({f.shape for f in frames}) == 1
    h = frames[0].shape[0]
    assert h > fa[0].shape[0] + fb[0].shape[0]  # two captioned panels, one above the other
    assert frames[0].dtype == np.uint8 and frames[-1].std() > 0
    three = D.side_by_side(
        [("astar", rec_a, fa), ("oracle", rec_b, fb), ("astar", rec_a, fa)], b.num_floors, int(b.width), 4
    )
    assert three[0].shape[0] > h + fa[0].shape[0]  # a third panel below
    # a panel whose episode ended holds its last frame: with the shorter episode on top, its rows stop changing
    (sa, fs), (la, fl) = sorted([(rec_a, fa), (rec_b, fb)], key=lambda p: len(p[1]))
    held = D.side_by_side([("s", sa, fs), ("l", la, fl)], b.num_floors, int(b.width), 4)
    top = fs[0].shape[0]  # the top panel is its caption plus a frame at least this tall
    for i in range(len(fs) - 1, len(held)):
        np.testing.assert_array_equal(held[i][:top], held[len(fs) - 1][:top])
    with pytest.raises(ValueError, match="at least two"):
        D.side_by_side([("astar", rec_a, fa)], b.num_floors, int(b.width), 4)


def test_a_learned_agent_is_shown_beside_the_planner_of_its_own_tier() -> None:
    from firenav.agents.base import make_agent

    for learned in D.shipped_learned_agents():
        tier = make_agent(learned).knowledge
        assert make_agent(D.TIER_PLANNER[tier]).knowledge == tier, (learned, tier)


def test_pictures_read_without_a_caption(tmp_path) -> None:
    """Floor titles, a legend, the step then the outcome in the title, and agent/target markers that stand out on
    fire (issue 26)."""
    from firenav.bench import pictures as P
    from firenav.env import render as R
    from firenav.world.draw import PALETTE as PLAN

    proto, b = H.resolve(H.Protocol(scenario="tiny", coverages=(0.2,), episodes=2, max_steps=40))
    slot, spec, _ = H.protocol_episodes(b, proto)[0][0]
    rec, fr = D.play(proto, b, "oracle", slot, spec, scale=8)
    out = P.labelled_episode(fr, "oracle", rec["tier"], rec, b.num_floors, int(b.width), 8)
    assert len(out) == len(fr) and len({f.shape for f in out}) == 1
    assert P.status_line("oracle", "future", rec, 0, len(fr))[0] == "oracle (tier future): step 0"
    last = P.status_line("oracle", "future", rec, len(fr) - 1, len(fr))
    assert last[0] == f"oracle (tier future): {rec['outcome']} after {rec['steps']} steps" and last[1] == P.WIN
    # the title bar holds text (not a flat bar), the legend strip holds every swatch colour
    assert out[0][:26].std() > 5
    legend = P.legend_strip(out[0].shape[1])
    for rgb in (R.AGENT_RGB, R.TARGET_RGB, R.FIRE_RGB):
        assert np.all(legend == np.asarray(rgb, np.uint8), axis=-1).any()
    # one colour scheme: the map's furniture is the plan picture's furniture
    assert np.array_equal(R.PALETTE.astype(np.uint8), PLAN[: len(R.PALETTE)])
    # markers: a haloed disc several pixels across, black and white around it, even on a burning cell
    kind = np.zeros((1, 9, 9), np.uint8)
    kind[:] = 1
    burn = np.ones((1, 9, 9), np.uint8)  # all burning
    z = np.zeros((1, 9, 9), np.float32)
    img = R.topdown_rgb(kind, burn, z, z, np.array([0, 4, 4]), 1, np.array([0, 1, 1]), scale=8)
    agent = np.all(img == np.asarray(R.AGENT_RGB, np.uint8), axis=-1)
    target = np.all(img == np.asarray(R.TARGET_RGB, np.uint8), axis=-1)
    assert agent.sum() >= 30 and target.sum() >= 30  # a one-cell dot was 8 x 8 = 64 px of the same colour as fire
    ys, xs = np.nonzero(agent)
    box = img[ys.min() - 4 : ys.max() + 5, xs.min() - 4 : xs.max() + 5]
    assert np.all(box == 0, axis=-1).any() and np.all(box == 255, axis=-1).any()  # the halo
