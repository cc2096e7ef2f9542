#!/usr/bin/env bash
# One entry point for people and CI: sets up .venv (idempotent) and runs a job.
#   bash scripts/run.sh demo   # the main job on the built-in paper building
#   bash scripts/run.sh test   # the whole test suite
#   bash scripts/run.sh lint   # ruff check + ruff format --check (config: pyproject.toml [tool.ruff])
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
stamp=.venv/.firenav-installed
if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ]; then
  .venv/bin/python -m pip install --quiet --upgrade pip
  # the CPU wheel: an unpinned torch would pull a multi-GB CUDA build
  .venv/bin/python -m pip install --quiet "torch==2.13.0"
  .venv/bin/python -m pip install --quiet -e ".[dev]"
  touch "$stamp"
fi
export SDL_VIDEODRIVER=${SDL_VIDEODRIVER:-dummy} SDL_AUDIODRIVER=${SDL_AUDIODRIVER:-dummy}
export PYGAME_HIDE_SUPPORT_PROMPT=1
job=${1:-demo}
shift || true
case "$job" in
  demo) exec .venv/bin/firenav demo "$@" ;;
  test) exec .venv/bin/python -m pytest "$@" ;;
  lint)
    # ruff is pinned in the dev extra: `ruff format` output changes between releases
    .venv/bin/ruff check . && exec .venv/bin/ruff format --check .
    ;;
  *) exec .venv/bin/firenav "$job" "$@" ;;
esac
