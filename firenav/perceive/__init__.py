"""Perception from the helmet's cameras (issue 29): a thermal segmenter and a map built from depth and pose.

- `net`, `segmenter`: the small U-Net, its files (safetensors + json) and inference;
- `detections`: the `detections` sensor (the segmenter's labels of the thermal frame, tier observed);
- `mapping`: the occupancy + semantic map of the floors walked, from depth frames, a drifting pose and labels;
- `frames`, `train`, `evaluate`, `cli`: frames along agents' routes, training and evaluation (these drive envs,
  agents and the harness, so they sit higher in the import stack than the rest; see tests/test_import_stack.py).

Nothing is imported here: torch loads only when a segmenter is used.
"""
