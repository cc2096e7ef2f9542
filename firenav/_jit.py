"""Numba helpers shared by the batched kernels."""

from __future__ import annotations

from typing import Callable

import numba as nb

#: below this many envs a batched kernel runs in the calling thread: launching threads costs more than it
#: saves, and spinning worker threads starve other processes on a busy 2-core machine
PARALLEL_MIN_BATCH = 8


class BatchKernel:
    """A batch kernel compiled twice from one Python function (its loop over envs uses `nb.prange`):
    serially for small batches and with threads for large ones. Call it like the function; `batch` picks."""

    def __init__(self, py_func: Callable, min_batch: int = PARALLEL_MIN_BATCH) -> None:
        self.py_func = py_func
        self.min_batch = min_batch
        self.serial = nb.njit(cache=True, nogil=True)(py_func)
        self.parallel = nb.njit(cache=True, nogil=True, parallel=True)(py_func)

    def __call__(self, batch: int, *args):
        kern = self.parallel if batch >= self.min_batch else self.serial
        return kern(*args)


def batch_kernel(py_func: Callable | None = None, *, min_batch: int = PARALLEL_MIN_BATCH):
    """Decorator form: `@batch_kernel` or `@batch_kernel(min_batch=256)` for cheap per-env work."""
    if py_func is None:
        return lambda fn: BatchKernel(fn, min_batch)
    return BatchKernel(py_func, min_batch)
