"""Batch kernels: the serial and the threaded build of one function must never share numba cache entries."""

from __future__ import annotations

import os
import subprocess
import sys

from firenav.env import kernels as AK

# A small batch kernel in a module of its own, so three fresh processes can share its on-disk cache quickly (the
# env's step kernel did the same in 60-100 s of compiling per process; the mechanism under test is BatchKernel's)
_KERNEL_MODULE = """
import numba as nb
from firenav._jit import BatchKernel

def _double(out, x):
    for i in nb.prange(x.shape[0]):
        out[i] = 2.0 * x[i]

double = BatchKernel(_double, threads_after_s=0)  # threads from the first call at 8 envs or more
"""

_PARALLEL_THEN_CHECK = """
import numpy as np, numba, jit_toy
x = np.arange(16.0); out = np.zeros(16)
jit_toy.double(16, out, x)
assert (out == 2 * x).all()
print(numba.threading_layer())  # raises if the 'threaded' kernel ran serial machine code
"""

_SERIAL_ONLY = """
import numpy as np, jit_toy
x = np.arange(4.0); out = np.zeros(4)
jit_toy.double(4, out, x)
assert (out == 2 * x).all()
print("ok")
"""


def test_serial_and_threaded_builds_have_their_own_cache_entries(tmp_path):
    assert AK.step_batch.serial.py_func.__qualname__ != AK.step_batch.parallel.py_func.__qualname__
    (tmp_path / "jit_toy.py").write_text(_KERNEL_MODULE)
    # fresh processes load both builds from the shared on-disk cache, in both orders: each must get its own
    # code (before the fix the threaded dispatcher ran serial code, and serial callers crashed on threaded code)
    for script in (_PARALLEL_THEN_CHECK, _SERIAL_ONLY, _PARALLEL_THEN_CHECK):
        env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"), NUMBA_NUM_THREADS="2")
        env["PYTHONPATH"] = os.pathsep.join([str(tmp_path), *sys.path])
        out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300, env=env)
        assert out.returncode == 0, out.stderr[-2000:]
        assert out.stdout.strip().splitlines()[-1] in ("omp", "tbb", "workqueue", "ok")
    assert len(list((tmp_path / "cache").rglob("*.nbi"))) == 2  # one index per build


def _noop(x):
    return x


def test_batch_kernel_picks_the_faster_build_and_keeps_probing():
    import time as _time

    from firenav._jit import BatchKernel

    k = BatchKernel(_noop, min_batch=8, probe_every=4, threads_after_s=0)
    calls = []
    delay = {"serial": 0.004, "parallel": 0.0005}

    def build(name):
        def run(*args):
            calls.append(name)
            _time.sleep(delay[name])
            return args

        return run

    k.serial, k.parallel = build("serial"), build("parallel")
    assert k(4, 1) == (1,) and calls == ["serial"]  # small batches: always serial, never timed
    assert k.prefers_threads(4) is False
    for _ in range(6):
        k(64, 1)
    assert k.prefers_threads(64) is True
    calls.clear()
    for _ in range(12):
        k(64, 1)
    assert calls.count("serial") == 3 and calls.count("parallel") == 9  # one probe of serial per 4 calls
    delay["parallel"] = 0.02  # another process now holds the second core: threads got slow
    for _ in range(40):
        k(64, 1)
    assert k.prefers_threads(64) is False
    calls.clear()
    for _ in range(8):
        k(64, 1)
    assert calls.count("serial") == 6 and calls.count("parallel") == 2


def test_threaded_build_waits_until_the_serial_one_has_run_long_enough(monkeypatch):
    """A short job never compiles the threaded build (it cost 157 s of a 345 s first demo); a long one gets it."""
    import time as _time

    import numba

    from firenav._jit import BatchKernel

    monkeypatch.setattr(numba.config, "NUMBA_NUM_THREADS", 2)
    k = BatchKernel(_noop, min_batch=2, threads_after_s=0.2)
    calls = []

    def build(name):
        def run(*args):
            calls.append(name)
            _time.sleep(0.01)
            return args

        return run

    k.serial, k.parallel = build("serial"), build("parallel")
    delay = [1.0]  # the first call compiles: a long one, which must not count as work

    def first(*args):
        calls.append("serial")
        _time.sleep(delay.pop() if delay else 0.01)
        return args

    k.serial = first
    for _ in range(5):
        k(16, 1)
    assert calls == ["serial"] * 5  # 1 s compiling + 40 ms of work: below the 0.2 s threshold, no threaded build
    for _ in range(100):
        k(16, 1)
        if "parallel" in calls:
            break
    assert "parallel" in calls  # past it: the threaded build is tried
    assert calls.index("parallel") > 5  # only after enough timed serial work (sleeps overshoot under load)
    monkeypatch.setattr(numba.config, "NUMBA_NUM_THREADS", 1)
    one = BatchKernel(_noop, min_batch=2, threads_after_s=0.0001)
    one.serial, one.parallel = build("serial"), build("parallel")
    calls.clear()
    for _ in range(10):
        one(16, 1)
    assert calls == ["serial"] * 10  # a single numba thread (a pool worker): never the threaded build
