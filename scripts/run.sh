#!/usr/bin/env bash
# One entry point for people and CI: sets up .venv (idempotent) and runs a job.
#   bash scripts/run.sh demo   # the main job on the built-in paper building (installs the base package only)
#   bash scripts/run.sh test   # the whole test suite (installs the dev extra: test-only dependencies), on two
#                              # workers; with arguments, plain pytest ARGS
#   bash scripts/run.sh lint   # ruff check + ruff format --check (config: pyproject.toml [tool.ruff])
#   bash scripts/run.sh serve|play|demos|... # any firenav command, with the extra it needs
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
say() { echo "[run.sh] $*" >&2; }
# --no-compile: Python compiles a module when first imported; byte-compiling all of torch at install took minutes
# pip says nothing while it unpacks and installs a wheel (torch: a minute or more): a line every 15 s says it works
tick() { local t=0; while sleep 15; do t=$((t + 15)); say "$1: still working (${t} s)"; done; }
step() {
  local what=$1 rc=0
  shift
  tick "$what" &
  local tp=$!
  "$@" || rc=$?
  kill "$tp" 2>/dev/null || true
  wait "$tp" 2>/dev/null || true
  return "$rc"
}
pipq() { .venv/bin/python -m pip install --no-compile --progress-bar on "$@" 2>&1 | { grep -v -e "^Requirement already satisfied" -e "is ignored: it is neither a file nor a directory" || true; }; }
if [ ! -x .venv/bin/python ]; then
  say "creating .venv (first run only)"
  "$PY" -m venv .venv
fi

# install firenav with the extras a job needs, once per extra (a stamp file each; redone when pyproject.toml changes)
install() {
  local extra=$1 stamp=.venv/.firenav-installed${1:+-$1}
  if [ -f "$stamp" ] && [ ! pyproject.toml -nt "$stamp" ]; then return; fi
  if [ ! -f .venv/.firenav-pip ]; then
    say "upgrading pip"
    step "upgrading pip" .venv/bin/python -m pip install --quiet --upgrade pip && touch .venv/.firenav-pip
  fi
  if ! .venv/bin/python -c "import torch" 2>/dev/null; then
    # the CPU wheel: an unpinned torch would pull a multi-GB CUDA build
    say "installing torch==2.13.0 (the largest package: about a minute from pip's cache, longer from the network)"
    step "installing torch" pipq "torch==2.13.0"
  fi
  say "installing firenav${extra:+[$extra]} (editable) and its dependencies"
  step "installing firenav${extra:+[$extra]}" pipq -e ".${extra:+[$extra]}"
  .venv/bin/python -c "import firenav" # fails here, not in the job, if the install did not work
  touch "$stamp"
}

export SDL_VIDEODRIVER=${SDL_VIDEODRIVER:-dummy} SDL_AUDIODRIVER=${SDL_AUDIODRIVER:-dummy}
export PYGAME_HIDE_SUPPORT_PROMPT=1
job=${1:-demo}
shift || true
case "$job" in
  demo) install "" && exec .venv/bin/firenav demo "$@" ;;
  test)
    install dev
    if [ $# -gt 0 ]; then exec .venv/bin/python -m pytest "$@"; fi
    # the whole suite: two pytest-xdist workers (one per core; a test file stays on one worker, so its module
    # fixtures are built once), then the tests that assert wall-clock time alone, with no worker beside them
    .venv/bin/python -m pytest -n "${FIRENAV_TEST_WORKERS:-2}" --dist loadfile -m "not timing"
    exec .venv/bin/python -m pytest -m timing
    ;;
  lint)
    install dev
    # ruff is pinned in the dev extra: `ruff format` output changes between releases
    .venv/bin/ruff check . && exec .venv/bin/ruff format --check .
    ;;
  serve) install dashboard && exec .venv/bin/firenav serve "$@" ;;
  play | demos) install demos && exec .venv/bin/firenav "$job" "$@" ;;
  *) install "" && exec .venv/bin/firenav "$job" "$@" ;;
esac
