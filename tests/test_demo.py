"""The main job's rule for its story episode, and its side-by-side video frames."""

from __future__ import annotations

import numpy as np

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
    frames = D.side_by_side(("astar", rec_a, fa), ("oracle", rec_b, fb))
    assert len(frames) == max(len(fa), len(fb)) and len({f.shape for f in frames}) == 1
    h = frames[0].shape[0]
    assert h > fa[0].shape[0] + fb[0].shape[0]  # two captioned panels, one above the other
    assert frames[0].dtype == np.uint8 and frames[-1].std() > 0
