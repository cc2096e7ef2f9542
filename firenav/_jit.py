"""Numba helpers shared by the batched kernels."""

from __future__ import annotations

import os
import time
import types
from collections.abc import Callable

import numba as nb
from numba import types as nbtypes
from numba.core import cgutils
from numba.extending import intrinsic

#: below this many envs a batched kernel runs in the calling thread: launching threads costs more than it
#: saves, and spinning worker threads starve other processes on a busy 2-core machine
PARALLEL_MIN_BATCH = 8

#: seconds a kernel's serial build must have run in this process before its threaded build is compiled and tried.
#: Compiling a threaded (parfor) build costs far more than the serial one: the raycaster's took 157 of the first
#: demo's 345 s of compiling, measured, to speed up work that lasted a few seconds. Long runs (training) pass this
#: within a minute and then get threads; FIRENAV_THREADS_AFTER_S overrides (0: threads from the first call).
THREADS_AFTER_S = float(os.environ.get("FIRENAV_THREADS_AFTER_S", "20"))


def _renamed(py_func: Callable, suffix: str) -> Callable:
    """The same function under another qualname. Numba names cache files after the qualname and index
    them by signature, not by compile flags, so without this the serial and the threaded build of one
    function share cache entries: each loaded the other's machine code (the threaded one then ran serially,
    or threaded code ran before numba had started its threads, which crashed)."""
    f = types.FunctionType(
        py_func.__code__, py_func.__globals__, py_func.__name__ + suffix, py_func.__defaults__, py_func.__closure__
    )
    f.__qualname__ = py_func.__qualname__ + suffix
    f.__module__ = py_func.__module__
    f.__doc__ = py_func.__doc__
    return f


class BatchKernel:
    """A batch kernel compiled twice from one Python function (its loop over envs uses `nb.prange`):
    serially and with threads. Call it like the function, with the batch size first.

    Below `min_batch` envs the serial build runs, and so it does while numba has a single thread (pool workers)
    and until the serial build has run `threads_after_s` seconds in all (a short job never pays for compiling
    the threaded build). From there on the faster build wins, measured as it runs:
    every `probe_every` calls the other build runs once, and a running mean of each build's seconds per
    call decides. On an idle 2-core machine that is the threaded build; with another process busy on the
    second core, a threaded call waits for a descheduled thread and was measured 10x slower than the
    serial one, so the kernel falls back to serial until threads pay again. Both builds compute the same
    result (envs never interact), so the choice never changes what an env does.
    """

    def __init__(
        self,
        py_func: Callable,
        min_batch: int = PARALLEL_MIN_BATCH,
        probe_every: int = 64,
        threads_after_s: float | None = None,
    ) -> None:
        self.py_func = py_func
        self.min_batch = min_batch
        self.probe_every = probe_every
        self.threads_after_s = THREADS_AFTER_S if threads_after_s is None else float(threads_after_s)
        self._serial_s = 0.0  # seconds the serial build ran at batches >= min_batch, before threads were allowed
        self._threads_ok = self.threads_after_s <= 0.0
        self.serial = nb.njit(cache=True, nogil=True)(py_func)
        self.parallel = nb.njit(cache=True, nogil=True, parallel=True)(_renamed(py_func, "_parallel"))
        self._warm = [False, False]  # a build's first call compiles or loads it: never timed
        self._stats: dict[int, list] = {}  # batch size -> [serial mean, threaded mean, calls]

    def __call__(self, batch: int, *args):
        if batch < self.min_batch:
            return self.serial(*args)
        if not self._threads_ok:
            if nb.config.NUMBA_NUM_THREADS <= 1:  # one thread (a pool worker): the threaded build cannot pay
                return self.serial(*args)
            if not self._warm[0]:  # the first call compiles or loads the build: its time is not work
                self._warm[0] = True
                return self.serial(*args)
            t0 = time.perf_counter()
            out = self.serial(*args)
            self._serial_s += time.perf_counter() - t0
            self._threads_ok = self._serial_s >= self.threads_after_s
            return out
        st = self._stats.setdefault(batch, [None, None, 0])
        st[2] += 1
        if st[1] is None:
            pick = 1
        elif st[0] is None:
            pick = 0
        else:
            pick = 1 if st[1] <= st[0] else 0
            if st[2] % self.probe_every == 0:
                pick = 1 - pick  # look at the other build now and then: the machine's load changes
        kern = self.parallel if pick else self.serial
        if not self._warm[pick]:
            self._warm[pick] = True
            st[2] -= 1
            return kern(*args)
        t0 = time.perf_counter()
        out = kern(*args)
        dt = time.perf_counter() - t0
        m = st[pick]
        st[pick] = dt if m is None else 0.8 * m + 0.2 * dt
        return out

    def prefers_threads(self, batch: int) -> bool | None:
        """Whether the threaded build is currently the faster one at this batch size (None before both were
        timed; False below min_batch)."""
        if batch < self.min_batch:
            return False
        st = self._stats.get(batch)
        return None if st is None or st[0] is None or st[1] is None else st[1] <= st[0]


def batch_kernel(py_func: Callable | None = None, *, min_batch: int = PARALLEL_MIN_BATCH):
    """Decorator form: `@batch_kernel` or `@batch_kernel(min_batch=256)` for cheap per-env work."""
    if py_func is None:
        return lambda fn: BatchKernel(fn, min_batch)
    return BatchKernel(py_func, min_batch)


# --- the first run's compile stage ------------------------------------------------------------------------------


class CompileWatch:
    """Counts numba compilations (cache misses: a kernel loaded from the disk cache fires no event) and names the
    kernel being compiled, for a progress line. Registered as a numba event listener while a stage is open."""

    def __init__(self, on_first: Callable[[], None] | None = None) -> None:
        self.count = 0
        self.current = ""
        self.seconds = 0.0
        self._stack: list[tuple[str, float]] = []
        self._on_first = on_first

    def start(self, name: str) -> None:
        if self.count == 0 and not self._stack and self._on_first is not None:
            self._on_first()
        self._stack.append((name, time.perf_counter()))
        self.current = name

    def end(self) -> None:
        name, t0 = self._stack.pop()
        self.count += 1
        if not self._stack:  # nested compiles (callees) are inside their caller's time
            self.seconds += time.perf_counter() - t0
        self.current = self._stack[-1][0] if self._stack else ""


def _kernel_name(dispatcher) -> str:
    f = getattr(dispatcher, "py_func", None)
    if f is None:
        return "?"
    mod = f.__module__.removeprefix("firenav.")
    return f"{mod}.{f.__qualname__}"


class CompileStage:
    """`with CompileStage(total=N) as st: ... st.advance()`: a progress line "compiling kernels (first run only)"
    that appears only once numba actually compiles something (a warm cache shows nothing), counts steps of the
    work done under it, names the kernel being compiled and ticks every second, so the first run never sits
    silent while numba compiles. On exit it says how many kernels were compiled and how long it took."""

    def __init__(
        self,
        total: int | None = None,
        unit: str = "step",
        desc: str = "compiling kernels (first run only)",
        echo: Callable[[str], None] | None = None,
        enabled: bool = True,
    ) -> None:
        self.total = total
        self.unit = unit
        self.desc = desc
        self.echo = echo
        self.enabled = enabled
        self.done = 0
        self.label = ""
        self.watch = CompileWatch(on_first=self._show)
        self._bar = None
        self._stop = None
        self._thread = None
        self._listener = None
        self._t0 = 0.0

    def _show(self) -> None:
        if not self.enabled or self._bar is not None:
            return
        import sys

        from tqdm import tqdm

        self._bar = tqdm(
            total=self.total, initial=self.done, unit=self.unit, desc=self.desc, file=sys.stderr, leave=True
        )
        self._refresh()

    def _refresh(self) -> None:
        bar = self._bar
        if bar is None:
            return
        now = self.watch.current or "-"
        what = f"{self.label}; " if self.label else ""
        bar.set_postfix_str(f"{what}{self.watch.count} kernels compiled, now {now}", refresh=True)

    def advance(self, label: str = "", n: int = 1) -> None:
        """One more step of the work under the stage done; `label` names the next one."""
        self.done += n
        self.label = label
        if self._bar is not None:
            self._bar.update(n)
            self._refresh()

    def set_label(self, label: str) -> None:
        self.label = label
        self._refresh()

    def __enter__(self) -> CompileStage:
        import threading

        from numba.core import event as ev

        watch = self.watch

        class _Listener(ev.Listener):
            def on_start(self, event) -> None:
                watch.start(_kernel_name(event.data.get("dispatcher")))

            def on_end(self, event) -> None:
                watch.end()

        self._listener = _Listener()
        ev.register("numba:compile", self._listener)
        self._t0 = time.perf_counter()
        self._stop = threading.Event()

        def tick() -> None:  # the elapsed time and the kernel's name move even inside one long compile
            while not self._stop.wait(1.0):
                self._refresh()

        self._thread = threading.Thread(target=tick, name="firenav-compile-progress", daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        from numba.core import event as ev

        self._stop.set()
        self._thread.join(2.0)
        ev.unregister("numba:compile", self._listener)
        if self._bar is not None:
            self._refresh()
            self._bar.close()
            self._bar = None
        if self.watch.count and self.echo is not None and self.enabled:
            where = nb.config.CACHE_DIR or "numba's __pycache__ folders"
            self.echo(
                f"compiled {self.watch.count} kernels in {time.perf_counter() - self._t0:.0f} s; cached for later "
                f"runs in {where}"
            )


# --- arrays without a reference count ---------------------------------------------------------------------------


@intrinsic
def borrowed(typingctx, arr):
    """The same array (data, shape, strides) without its reference count: a view whose meminfo is NULL.

    Why: numba increfs and decrefs every array it passes to a function that is not fully inlined, and every view
    it makes (`a[b]`), with an atomic `lock inc` / `lock dec` on the array's meminfo. In the camera's column loop
    that happened about 30 times per column (a dozen arrays per `cast_column` call, in and out): the atomics,
    each a full barrier that stalls the pipeline, took about a third of a thermal frame's CPU time (perf: 27-33 %
    of its samples on two instructions of NRT_incref / NRT_decref). A NULL meminfo makes both a test and a jump.
    Use only for arrays whose owner outlives every use inside one kernel call (arguments and views of them), and
    never return one from a kernel to Python.
    """
    if not isinstance(arr, nbtypes.Array):
        return None

    def codegen(context, builder, signature, args):
        src = context.make_array(arr)(context, builder, value=args[0])
        out = context.make_array(arr)(context, builder)
        out.meminfo = cgutils.get_null_value(out.meminfo.type)
        out.parent = cgutils.get_null_value(out.parent.type)
        out.nitems = src.nitems
        out.itemsize = src.itemsize
        out.data = src.data
        out.shape = src.shape
        out.strides = src.strides
        return out._getvalue()

    return arr(arr), codegen
