#!/usr/bin/env bash
# The two demonstration datasets of the camera-agent ablation (benchmarks/demos_ablation.py --preset camera), with
# the camera preset's sensors (thermal 64 x 64, pointgoal, waypoint, vitals, seen_fire, seen_waypoint):
#   human-style-camera-v0: 20 episodes played through `firenav play --keys` (the same code path as live play)
#       from the shipped key log results/demos/human_style_keys.txt. That log was written by a SCRIPTED player
#       (`firenav demos keylog`: the fire-waypoint direction plus look-arounds and wrong turns), not by a person;
#       `firenav demos keylog ... --config camera` writes the same keys (the player's moves do not depend on
#       the stored sensors).
#   expert-fw-camera-v0: the fire-waypoint expert on the same 20 episodes (play session seed 0 is protocol seed
#       100; episode k is coverage level k mod 4, slot k div 4, so 5 slots x 4 levels under --seed 100).
# Both are deterministic (same seeds, same key log) and gitignored (results/demos/.gitignore: *-v0/).
# Usage: bash benchmarks/demos_camera_datasets.sh [FIRENAV]   (FIRENAV defaults to .venv/bin/firenav)
set -euo pipefail
cd "$(dirname "$0")/.."
FIRENAV=${1:-.venv/bin/firenav}
OUT=results/demos
rm -rf "$OUT/human-style-camera-v0" "$OUT/expert-fw-camera-v0"
"$FIRENAV" play --keys "$OUT/human_style_keys.txt" --scenario paper --coverage 0.1,0.3,0.5,0.7 --seed 0 \
    --protocol certified --config camera --out "$OUT/human-style-camera-v0"
"$FIRENAV" demos record --agent fire-waypoint --protocol certified --seed 100 --episodes 5 \
    --coverage 0.1,0.3,0.5,0.7 --config camera --out "$OUT/expert-fw-camera-v0"
"$FIRENAV" demos list "$OUT"
