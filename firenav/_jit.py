"""Numba helpers shared by the batched kernels."""

from __future__ import annotations

import types
from typing import Callable

import numba as nb

#: below this many envs a batched kernel runs in the calling thread: launching threads costs more than it
#: saves, and spinning worker threads starve other processes on a busy 2-core machine
PARALLEL_MIN_BATCH = 8


def _renamed(py_func: Callable, suffix: str) -> Callable:
    """The same function under another qualname. Numba names cache files after the qualname and index
    them by signature, not by compile flags, so without this the serial and the threaded build of one
    function share cache entries: each loaded the other's machine code (the threaded one then ran serially,
    or threaded code ran before numba had started its threads, which crashed)."""
    f = types.FunctionType(py_func.__code__, py_func.__globals__, py_func.__name__ + suffix, py_func.__defaults__,
                           py_func.__closure__)
    f.__qualname__ = py_func.__qualname__ + suffix
    f.__module__ = py_func.__module__
    f.__doc__ = py_func.__doc__
    return f


class BatchKernel:
    """A batch kernel compiled twice from one Python function (its loop over envs uses `nb.prange`):
    serially for small batches and with threads for large ones. Call it like the function; `batch` picks."""

    def __init__(self, py_func: Callable, min_batch: int = PARALLEL_MIN_BATCH) -> None:
        self.py_func = py_func
        self.min_batch = min_batch
        self.serial = nb.njit(cache=True, nogil=True)(py_func)
        self.parallel = nb.njit(cache=True, nogil=True, parallel=True)(_renamed(py_func, "_parallel"))

    def __call__(self, batch: int, *args):
        kern = self.parallel if batch >= self.min_batch else self.serial
        return kern(*args)


def batch_kernel(py_func: Callable | None = None, *, min_batch: int = PARALLEL_MIN_BATCH):
    """Decorator form: `@batch_kernel` or `@batch_kernel(min_batch=256)` for cheap per-env work."""
    if py_func is None:
        return lambda fn: BatchKernel(fn, min_batch)
    return BatchKernel(py_func, min_batch)
