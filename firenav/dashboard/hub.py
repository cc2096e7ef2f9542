"""The WebSocket hub: one sender per client, bounded queues, latest state wins.

Each client has two outgoing slots:
- the frame slot holds one frame: a newer frame replaces one not yet sent (counted as superseded), so a slow
  client sees fewer, newer pictures and never a backlog;
- the control queue (layout, roll calls, replay state, errors, pongs) is bounded (`CONTROL_QUEUE`): a client
  that lets it fill is too slow to be served and is closed.
Broadcasting is a pointer swap per client (the frame is serialised once), and every client's sends run in its
own task with a timeout, so one stalled socket cannot hold up the others.
"""

from __future__ import annotations

import asyncio
import itertools
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Optional

CONTROL_QUEUE = 64
SEND_TIMEOUT_S = 10.0
MAX_BAD_MESSAGES = 50
_ids = itertools.count(1)


@dataclass
class ClientStats:
    frames_sent: int = 0
    frames_superseded: int = 0
    control_sent: int = 0
    bad_messages: int = 0


@dataclass
class Client:
    """One connected browser (or load-test client)."""

    send: Callable[[str], Any]
    """Coroutine function that sends one text frame (the WebSocket's send_text)."""
    close: Callable[[int, str], Any]
    """Coroutine function closing the socket with a code and reason."""
    id: int = field(default_factory=lambda: next(_ids))
    view: str = "live"
    """'live' or a replay id."""
    player: Any = None
    stats: ClientStats = field(default_factory=ClientStats)
    _frame: Optional[str] = None
    _control: deque = field(default_factory=deque)
    _wake: asyncio.Event = field(default_factory=asyncio.Event)
    closed: bool = False

    def push_frame(self, text: str) -> None:
        if self.closed:
            return
        if self._frame is not None:
            self.stats.frames_superseded += 1
        self._frame = text
        self._wake.set()

    def push_control(self, text: str) -> bool:
        """Queue a control message; False (and the client is marked for closing) if its queue is full."""
        if self.closed:
            return False
        if len(self._control) >= CONTROL_QUEUE:
            self.closed = True
            self._wake.set()
            return False
        self._control.append(text)
        self._wake.set()
        return True

    async def sender(self) -> None:
        """Send until closed: control messages first (in order), then the newest frame."""
        try:
            while not self.closed:
                await self._wake.wait()
                self._wake.clear()
                while self._control and not self.closed:
                    await asyncio.wait_for(self.send(self._control.popleft()), SEND_TIMEOUT_S)
                    self.stats.control_sent += 1
                if self._frame is not None and not self.closed:
                    text, self._frame = self._frame, None
                    await asyncio.wait_for(self.send(text), SEND_TIMEOUT_S)
                    self.stats.frames_sent += 1
            await self._close(1013, "client too slow")
        except TimeoutError:
            self.closed = True
            await self._close(1013, "send timed out")
        except Exception:  # the socket went away: the receive side ends the connection
            self.closed = True

    async def _close(self, code: int, reason: str) -> None:
        try:
            await asyncio.wait_for(self.close(code, reason), 2.0)
        except Exception:
            pass


class Hub:
    """The set of connected clients."""

    def __init__(self) -> None:
        self.clients: dict[int, Client] = {}
        self.latest_live: Optional[str] = None
        self.latest_par: Optional[str] = None

    def add(self, client: Client) -> None:
        self.clients[client.id] = client

    def remove(self, client: Client) -> None:
        client.closed = True
        client._wake.set()
        self.clients.pop(client.id, None)

    def broadcast_live(self, frame_text: str) -> None:
        self.latest_live = frame_text
        for c in list(self.clients.values()):
            if c.view == "live":
                c.push_frame(frame_text)

    def broadcast_control(self, text: str, live_only: bool = False) -> None:
        for c in list(self.clients.values()):
            if not live_only or c.view == "live":
                c.push_control(text)

    def stats(self) -> dict[str, Any]:
        cs = list(self.clients.values())
        return {
            "clients": len(cs),
            "frames_sent": sum(c.stats.frames_sent for c in cs),
            "frames_superseded": sum(c.stats.frames_superseded for c in cs),
            "bad_messages": sum(c.stats.bad_messages for c in cs),
        }
