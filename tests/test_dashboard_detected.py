"""The dashboard's "detected" layer: each firefighter's helmet camera, labelled by the segmenter, mapped."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("torch")


def test_live_incident_streams_each_firefighters_detected_map():
    from firenav.dashboard.detected import UNSEEN, decode_detected
    from firenav.dashboard.incident import IncidentConfig, LiveIncident
    from firenav.dashboard.messages import Frame
    from firenav.perceive.mapping import truth_classes
    from firenav.sensors.semantic_classes import SEMANTIC_CLASSES

    off = LiveIncident(IncidentConfig(plan="tiny", firefighters=2, coverage=0.1, seed=3))
    assert all(ff.detected is None for ff in off.frame().firefighters)  # off by default: no cost, no field
    inc = LiveIncident(IncidentConfig(plan="tiny", firefighters=2, coverage=0.1, seed=3, detections=True))
    for _ in range(6):
        inc.step()
    fr = Frame.model_validate_json(inc.frame().model_dump_json())  # survives the wire format
    shape = inc.building.kind.shape
    truth = truth_classes(inc.building.kind)
    maps = []
    for ff in fr.firefighters:
        assert ff.detected is not None
        m = decode_detected(ff.detected, shape)
        seen = m != UNSEEN
        assert seen.sum() >= 5  # the camera has seen part of the building
        walls = seen & (m == SEMANTIC_CLASSES["wall"])
        assert walls.any() and (truth[walls] == SEMANTIC_CLASSES["wall"]).mean() >= 0.7
        maps.append(m)
    assert not np.array_equal(maps[0], maps[1])  # one map per firefighter, from their own walk
    # the camera's cue, when there is one, names a class and a side ("Door on your left, 2 metres.")
    cues = [ff.detected_cue for ff in fr.firefighters if ff.detected_cue]
    assert cues  # (deterministic: seed 3 has fire, doors and the person in view by step 6)
    for cue in cues:
        assert cue.split()[0] in ("Fire", "Person", "Door", "Stairs", "Exit") and "metre" in cue
    with pytest.raises(ValueError, match="cells"):
        decode_detected(fr.firefighters[0].detected, (1, 2, 3))
