"""What acting and replay share about observations: the storage codecs (how an entry is kept: float16 backbone
features, int8 map crops, uint8 thermal frames) and the frame stacker that builds an acting state exactly as
`firenav.training.replay.ReplayMemory` rebuilds it from single-frame slots. Play-time code (the policy, the
benchmark agents) needs these; the replay memory itself is the training core's."""

from __future__ import annotations

import numpy as np

#: storage codecs: how an observation entry is kept (int8 q = round(127 x) for entries in [-1, 1])
CODECS = ("float32", "float16", "int8", "uint8")


def _encode(x: np.ndarray, codec: str) -> np.ndarray:
    if codec == "int8":
        return np.rint(np.clip(x, -1.0, 1.0) * 127.0).astype(np.int8)
    return np.asarray(x).astype(codec, copy=False)


def _decode(x: np.ndarray, codec: str) -> np.ndarray:
    if codec == "int8":
        return x.astype(np.float32) * np.float32(1.0 / 127.0)
    if codec == "uint8":
        return x
    return x.astype(np.float32)


class FrameStacker:
    """Stacks the last k frames per env for acting, restarting a stack (first frame repeated) at episode starts,
    exactly as `ReplayMemory` rebuilds them."""

    def __init__(self, k: int) -> None:
        self.k = int(k)
        self.buf: np.ndarray | None = None

    def push(self, frame: np.ndarray, first: np.ndarray) -> np.ndarray:
        """frame [N, ...] newest; first bool [N]: the frame starts an episode. Returns [N, k, ...]."""
        if self.buf is None or self.buf.shape[0] != frame.shape[0] or self.buf.shape[2:] != frame.shape[1:]:
            self.buf = np.repeat(frame[:, None], self.k, axis=1).copy()
            return self.buf.copy()
        self.buf[:, :-1] = self.buf[:, 1:]
        self.buf[:, -1] = frame
        f = np.flatnonzero(first)
        if f.size:
            self.buf[f] = frame[f][:, None]
        return self.buf.copy()
