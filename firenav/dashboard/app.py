"""The FastAPI application of `firenav serve`: one page, a JSON API, one WebSocket.

    GET /                 the dashboard page (static/index.html; plain JS modules, no build step)
    GET /static/...       its modules and style sheet
    GET /api/catalog      live source and replays on offer (`Catalog`)
    GET /api/replays/ID   one replay's state (404 for an unknown id; ids are never paths)
    GET /api/state        the latest live frame and roll call
    GET /api/schema       JSON Schema of every message
    WS  /ws               frames, roll calls and replay control (`firenav.dashboard.messages`)

Security: the server binds 127.0.0.1 unless told otherwise (`check_bind`: any other address needs a token).
With a token every HTTP request and the WebSocket must carry it: ``Authorization: Bearer T``, ``?token=T``
(the page's first load; it then gets an HttpOnly SameSite=Strict cookie), or that cookie. A WebSocket whose
Origin header names another host is refused (cross-site WebSocket hijacking).

DNS rebinding: a page on evil.example whose name is re-pointed at 127.0.0.1 talks to this server as a same-origin
page, so Origin checks cannot catch it; its requests still carry ``Host: evil.example``. Every HTTP request and
WebSocket must name an allowed host (`allowed_hosts`: localhost, 127.0.0.1, [::1], the address bound, and those
given by ``--allowed-host``), else 400 / close 1008. Every response carries a Content-Security-Policy (scripts and
connections from this origin only, no framing) and X-Frame-Options: DENY (clickjacking).

Why one file of about 550 lines: the server's whole surface (routes, WebSocket, and the security checks on host,
origin and token) in one file, so that what is exposed is reviewed in one place.
"""

from __future__ import annotations

import asyncio
import hmac
import ipaddress
import json
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from contextlib import asynccontextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional
from urllib.parse import urlsplit

from fastapi import FastAPI, HTTPException, Request, WebSocket, WebSocketDisconnect
from fastapi.responses import FileResponse, JSONResponse, Response
from fastapi.staticfiles import StaticFiles

from firenav.assist.schema import ErrorReport
from firenav.dashboard.hub import MAX_BAD_MESSAGES, Client, Hub
from firenav.dashboard.incident import LiveIncident
from firenav.dashboard.messages import (
    Catalog,
    ErrorMessage,
    Hello,
    ParRequest,
    Pause,
    Ping,
    Play,
    Pong,
    ReplayRequest,
    ReplayState,
    Seek,
    Speed,
    Watch,
    dumps,
    layout_of,
    parse_client_message,
)
from firenav.dashboard.replay import Recorder, Replay, ReplayCatalog, ReplayError

STATIC = Path(__file__).resolve().parent / "static"
COOKIE = "firenav_token"
#: uvicorn's WebSocket settings: a hard 64 KiB frame limit (past it the sender is cut off; the app refuses
#: anything over 4 KiB politely), no per-message deflate (compressing every frame once per client cost more CPU
#: than the whole simulation; a frame is ~18 kB, 36 kB/s at the default 2 updates/s)
UVICORN_WS = {"ws_max_size": 65536, "ws_per_message_deflate": False, "ws_ping_interval": 20.0}
TOKEN_ENV = "FIRENAV_DASHBOARD_TOKEN"


@dataclass
class ServerConfig:
    """What `create_app` serves."""

    incident: Optional[LiveIncident] = None
    """The live incident (None: replays only)."""
    rate_hz: float = 2.0
    """Live updates per second (one simulated second each); 0: step only through `DashboardServer.advance`."""
    replays: Optional[Path] = None
    """Folder of recordings and benchmark runs offered as replays."""
    record: Optional[Path] = None
    """Folder to record each live incident into (NAME.jsonl)."""
    token: Optional[str] = None
    """Shared secret every request must carry (required off loopback)."""
    bind_host: str = "127.0.0.1"
    """The address the server binds (allowed in the Host header unless it is a wildcard such as 0.0.0.0)."""
    allowed_hosts: tuple[str, ...] = ()
    """Further host names the Host header may carry (`firenav serve --allowed-host`), e.g. the machine's name."""


LOOPBACK_NAMES = ("localhost", "127.0.0.1", "::1")


def allowed_hosts(config: ServerConfig) -> frozenset[str]:
    """Host names (lower case, no port, IPv6 without brackets) the Host header may carry."""
    names = set(LOOPBACK_NAMES)
    bind = config.bind_host.strip("[]").lower()
    if bind not in ("0.0.0.0", "::", ""):
        names.add(bind)
    names.update(h.strip().strip("[]").lower() for h in config.allowed_hosts if h.strip())
    return frozenset(names)


def host_name(header: Optional[str]) -> str:
    """The host of a Host header without its port: 'localhost:8765' -> 'localhost', '[::1]:80' -> '::1'."""
    h = (header or "").strip().lower()
    if h.startswith("["):
        return h[1 : h.find("]")] if "]" in h else ""
    return h.rsplit(":", 1)[0] if h.count(":") == 1 else h


def security_headers(host: str) -> dict[str, str]:
    """Headers on every response: the page's scripts, styles and socket come from this origin only; no framing."""
    csp = (
        "default-src 'self'; script-src 'self'; style-src 'self' 'unsafe-inline'; img-src 'self' data:; "
        f"connect-src 'self' ws://{host} wss://{host}; object-src 'none'; base-uri 'none'; form-action 'none'; "
        "frame-ancestors 'none'"
    )
    return {
        "Content-Security-Policy": csp,
        "X-Frame-Options": "DENY",
        "X-Content-Type-Options": "nosniff",
        "Referrer-Policy": "no-referrer",
        "Cache-Control": "no-store",
    }


def is_loopback(host: str) -> bool:
    if host in ("localhost",):
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def check_bind(host: str, token: Optional[str]) -> None:
    """ValueError unless `host` is a loopback address or a token is set."""
    if not is_loopback(host) and not token:
        raise ValueError(f"binding {host} exposes the dashboard beyond this machine: give --token or set {TOKEN_ENV}")
    if token is not None and len(token) < 8:
        raise ValueError("the token must be at least 8 characters")


class DashboardServer:
    """The hub, the live loop and the replay players behind the app (one per app)."""

    def __init__(self, config: ServerConfig) -> None:
        self.config = config
        self.hub = Hub()
        self.catalog = ReplayCatalog(config.replays)
        self.incident = config.incident
        self._lock = threading.Lock()
        # the simulation runs on one thread of its own: steps are sequential, and one thread means one malloc
        # arena (a pool of threads grew the server's memory by an arena per thread it used)
        self._sim = ThreadPoolExecutor(max_workers=1, thread_name_prefix="firenav-sim")
        self._loop: Optional[asyncio.AbstractEventLoop] = None
        self._task: Optional[asyncio.Task] = None
        self._last_par = ""
        self._recorder: Optional[Recorder] = None
        self._rec_incident = -1
        self.layout_text = (
            None
            if self.incident is None
            else dumps(layout_of(self.incident.building, [p.target for p in self.incident.people]))
        )
        if self.incident is not None:
            self._publish(self._frame_text())

    # --- live -------------------------------------------------------------------------------------------
    def _frame_text(self) -> str:
        inc = self.incident
        text = dumps(inc.frame())
        if self.config.record is not None:
            if self._recorder is None or self._rec_incident != inc.incident:
                if self._recorder is not None:
                    self._recorder.close()
                name = time.strftime("live-%Y%m%d-%H%M%S") + f"-{inc.incident}"
                self._recorder = Recorder(
                    Path(self.config.record),
                    name,
                    layout_of(inc.building),
                    {
                        "title": f"live incident {inc.incident} on {inc.building.name}",
                        "plan": inc.config.plan,
                        "seed": inc.config.seed + inc.incident,
                        "firefighters": inc.config.firefighters,
                    },
                )
                self._rec_incident = inc.incident
            self._recorder.write(text)
        return text

    def _step_sync(self) -> tuple[str, Optional[str], bool]:
        with self._lock:
            before = self.incident.incident
            self.incident.step()
            text = self._frame_text()
            par = self.incident.par_status()
            new_layout = self.incident.incident != before
            if new_layout:
                self.layout_text = dumps(layout_of(self.incident.building, [p.target for p in self.incident.people]))
            return text, None if par is None else dumps(par), new_layout

    def _publish(self, text: str, par: Optional[str] = None, new_layout: bool = False) -> None:
        if new_layout and self.layout_text:
            self.hub.broadcast_control(self.layout_text, live_only=True)
        self.hub.broadcast_live(text)
        if par is not None and par != self._last_par:
            self._last_par = par
            self.hub.latest_par = par
            self.hub.broadcast_control(par, live_only=True)

    async def step_once(self) -> None:
        text, par, new_layout = await asyncio.get_running_loop().run_in_executor(self._sim, self._step_sync)
        self._publish(text, par, new_layout)

    async def live_loop(self) -> None:
        period = 1.0 / float(self.config.rate_hz)
        loop = asyncio.get_running_loop()
        nxt = loop.time()
        while True:
            await self.step_once()
            nxt += period
            delay = nxt - loop.time()
            if delay < -period:  # fell behind (busy machine): do not burst to catch up
                nxt = loop.time()
                delay = 0.0
            await asyncio.sleep(max(delay, 0.0))

    def advance(self, n: int = 1, timeout: float = 30.0) -> None:
        """Step the live incident n times from another thread (tests; `rate_hz` 0) and wait for the frames."""
        if self._loop is None:
            raise RuntimeError("the server is not running")
        for _ in range(int(n)):
            asyncio.run_coroutine_threadsafe(self.step_once(), self._loop).result(timeout)

    def start_par(self) -> str:
        with self._lock:
            par = self.incident.start_par()
            return dumps(self.incident.par_status() or par)

    async def startup(self) -> None:
        self._loop = asyncio.get_running_loop()
        if self.incident is not None and self.config.rate_hz > 0:
            self._task = asyncio.create_task(self.live_loop())

    async def shutdown(self) -> None:
        if self._task is not None:
            self._task.cancel()
        for c in list(self.hub.clients.values()):
            self.hub.remove(c)
        if self._recorder is not None:
            self._recorder.close()
            self._recorder = None
        self._sim.shutdown(wait=False, cancel_futures=True)

    # --- one connection ----------------------------------------------------------------------------------
    async def serve_client(self, ws: WebSocket) -> None:
        await ws.accept()
        client = Client(send=ws.send_text, close=lambda code, reason: ws.close(code, reason))
        self.hub.add(client)
        sender = asyncio.create_task(client.sender())
        try:
            client.push_control(dumps(Hello(client=client.id)))
            client.push_control(dumps(self._catalog()))
            if self.incident is not None:
                self._watch_live(client)
            while not client.closed:
                msg = await ws.receive()
                if msg["type"] == "websocket.disconnect":
                    break
                text = msg.get("text")
                parsed = parse_client_message(text if text is not None else msg.get("bytes"))
                if isinstance(parsed, ErrorReport):
                    client.stats.bad_messages += 1
                    client.push_control(dumps(ErrorMessage(report=parsed)))
                    if client.stats.bad_messages >= MAX_BAD_MESSAGES:
                        client.push_control(
                            dumps(
                                ErrorMessage(
                                    report=ErrorReport(
                                        error="invalid_request", message="too many invalid messages: closing"
                                    )
                                )
                            )
                        )
                        await asyncio.sleep(0.05)
                        client.closed = True
                        await ws.close(1008, "too many invalid messages")
                        break
                    continue
                await self._handle(client, parsed)
        except (WebSocketDisconnect, RuntimeError):
            pass
        finally:
            if client.player is not None:
                client.player.stop()
            self.hub.remove(client)
            sender.cancel()

    def _catalog(self) -> Catalog:
        return Catalog(live=self.incident is not None, replays=self.catalog.entries())

    def _watch_live(self, client: Client) -> None:
        if client.player is not None:
            client.player.stop()
            client.player = None
        client.view = "live"
        if self.layout_text:
            client.push_control(self.layout_text)
        if self.hub.latest_par:
            client.push_control(self.hub.latest_par)
        if self.hub.latest_live:
            client.push_frame(self.hub.latest_live)

    async def _handle(self, client: Client, m: Any) -> None:
        def error(message: str, field: Optional[str] = None) -> None:
            client.push_control(
                dumps(ErrorMessage(report=ErrorReport(error="invalid_request", field=field, message=message)))
            )

        if isinstance(m, Ping):
            client.push_control(dumps(Pong(id=m.id, server_time=time.time())))
        elif isinstance(m, ParRequest):
            if self.incident is None or client.view != "live":
                return error("a roll call needs the live incident (watch live first)")
            par = await asyncio.get_running_loop().run_in_executor(self._sim, self.start_par)
            self._last_par = par
            self.hub.latest_par = par
            self.hub.broadcast_control(par, live_only=True)
        elif isinstance(m, Watch):
            if self.incident is None:
                return error("this server has no live incident (firenav serve --live N)", "source")
            self._watch_live(client)
        elif isinstance(m, ReplayRequest):
            try:
                rep = await asyncio.to_thread(self.catalog.load, m.id)
            except ReplayError as exc:
                return error(str(exc), "id")
            if client.player is not None:
                client.player.stop()
            client.view = rep.id
            client.player = Player(client, rep)
            client.push_control(dumps(rep.layout))
            client.player.show()
        elif isinstance(m, (Seek, Speed, Play, Pause)):
            if client.player is None:
                return error("no replay is loaded (send a replay request first)")
            client.player.command(m)


class Player:
    """One client's replay: a cursor over the frames, played at 1 simulated second per second times `speed`."""

    def __init__(self, client: Client, replay: Replay) -> None:
        self.client = client
        self.replay = replay
        self.step = 0
        self.speed = 1.0
        self.playing = False
        self._task: Optional[asyncio.Task] = None

    def state(self) -> ReplayState:
        return ReplayState(
            id=self.replay.id,
            title=self.replay.title,
            steps=len(self.replay.frames),
            step=self.step,
            speed=self.speed,
            playing=self.playing,
            note=self.replay.note,
        )

    def show(self) -> None:
        self.client.push_control(dumps(self.state()))
        self.client.push_frame(self.replay.frames[self.step])

    def command(self, m: Any) -> None:
        if isinstance(m, Seek):
            self.step = min(int(m.step), len(self.replay.frames) - 1)
        elif isinstance(m, Speed):
            self.speed = float(m.value)
        elif isinstance(m, Play):
            if self.step >= len(self.replay.frames) - 1:
                self.step = 0
            self.playing = True
            if self._task is None or self._task.done():
                self._task = asyncio.create_task(self._run())
        elif isinstance(m, Pause):
            self.playing = False
        self.show()

    async def _run(self) -> None:
        while self.playing and not self.client.closed:
            await asyncio.sleep(1.0 / self.speed)
            if not self.playing:
                break
            if self.step >= len(self.replay.frames) - 1:
                self.playing = False
                self.client.push_control(dumps(self.state()))
                break
            self.step += 1
            self.client.push_frame(self.replay.frames[self.step])
            if self.step % 10 == 0:
                self.client.push_control(dumps(self.state()))

    def stop(self) -> None:
        self.playing = False
        if self._task is not None:
            self._task.cancel()


def create_app(config: ServerConfig) -> FastAPI:
    """The dashboard application; `app.state.server` is its `DashboardServer`."""
    server = DashboardServer(config)
    token = config.token
    hosts = allowed_hosts(config)

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        await server.startup()
        try:
            yield
        finally:
            await server.shutdown()

    app = FastAPI(
        title="firenav incident commander's dashboard",
        lifespan=lifespan,
        docs_url=None,
        redoc_url=None,
        openapi_url=None,
    )
    app.state.server = server

    def presented(headers: Any, query: Any, cookies: Any) -> Optional[str]:
        auth = headers.get("authorization", "")
        if auth.lower().startswith("bearer "):
            return auth[7:].strip()
        return query.get("token") or cookies.get(COOKIE)

    def authorised(value: Optional[str]) -> bool:
        return token is None or (value is not None and hmac.compare_digest(value.encode(), token.encode()))

    @app.middleware("http")
    async def auth(request: Request, call_next: Any) -> Response:
        host = request.headers.get("host", "")
        if host_name(host) not in hosts:  # DNS rebinding: a foreign name pointed at this machine
            response: Response = JSONResponse(
                {
                    "error": "invalid_host",
                    "message": f"host {host!r} is not served here (firenav serve --allowed-host)",
                },
                400,
            )
        elif not authorised(presented(request.headers, request.query_params, request.cookies)):
            response = JSONResponse({"error": "unauthorized", "message": "this dashboard needs its token"}, 401)
        else:
            response = await call_next(request)
            if token is not None and request.query_params.get("token"):
                response.set_cookie(COOKIE, token, httponly=True, samesite="strict")
        response.headers.update(security_headers(host if host_name(host) in hosts else "127.0.0.1"))
        return response

    @app.api_route("/", methods=["GET", "HEAD"])
    async def index() -> FileResponse:
        return FileResponse(STATIC / "index.html", media_type="text/html")

    app.mount("/static", StaticFiles(directory=STATIC), name="static")

    @app.get("/api/catalog")
    async def catalog() -> Response:
        return Response(dumps(server._catalog()), media_type="application/json")

    @app.get("/api/replays/{replay_id}")
    async def replay(replay_id: str) -> Response:
        try:
            rep = await asyncio.to_thread(server.catalog.load, replay_id)
        except ReplayError as exc:
            raise HTTPException(404, str(exc)) from None
        return Response(
            dumps(
                ReplayState(
                    id=rep.id, title=rep.title, steps=len(rep.frames), step=0, speed=1.0, playing=False, note=rep.note
                )
            ),
            media_type="application/json",
        )

    @app.get("/api/state")
    async def state() -> Response:
        live = server.hub.latest_live
        par = server.hub.latest_par
        body = f'{{"frame": {live or "null"}, "par": {par or "null"}, "hub": {json.dumps(server.hub.stats())}}}'
        return Response(body, media_type="application/json")

    @app.get("/api/schema")
    async def schema() -> JSONResponse:
        from firenav.dashboard import messages as M

        return JSONResponse(
            {
                name: getattr(M, name).model_json_schema()
                for name in ("Layout", "Frame", "ParStatus", "ReplayState", "Catalog", "Hello", "Pong", "ErrorMessage")
            }
        )

    @app.websocket("/ws")
    async def ws_endpoint(ws: WebSocket) -> None:
        if host_name(ws.headers.get("host")) not in hosts:
            await ws.close(1008, "host not served here")
            return
        if not authorised(presented(ws.headers, ws.query_params, ws.cookies)):
            await ws.close(1008, "unauthorized")
            return
        origin = ws.headers.get("origin")
        if origin and urlsplit(origin).netloc != ws.headers.get("host", ""):
            await ws.close(1008, "cross-origin WebSocket refused")
            return
        await server.serve_client(ws)

    return app


class BackgroundServer:
    """Run an app under uvicorn in a thread (tests, benchmarks, screenshots): `with BackgroundServer(app) as s:`
    then `s.url`. Binds 127.0.0.1 on a free port unless told otherwise."""

    def __init__(self, app: FastAPI, host: str = "127.0.0.1", port: int = 0, send_buffer: Optional[int] = None) -> None:
        import socket

        import uvicorn

        self.app = app
        # a listening socket of our own: accepted sockets inherit its SO_SNDBUF (tests make it small so a client
        # that stops reading backs the server up within a few frames, not after megabytes of kernel buffer)
        self.sock = socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        if send_buffer:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, int(send_buffer))
        self.sock.bind((host, port))
        self.config = uvicorn.Config(app, host=host, port=port, log_level="warning", **UVICORN_WS, lifespan="on")
        self.server = uvicorn.Server(self.config)
        self.thread = threading.Thread(
            target=self.server.run, kwargs={"sockets": [self.sock]}, name="firenav-dashboard", daemon=True
        )
        self.url = ""

    def __enter__(self) -> BackgroundServer:
        self.thread.start()
        t0 = time.monotonic()
        while not self.server.started:
            if not self.thread.is_alive() or time.monotonic() - t0 > 30:
                raise RuntimeError("the dashboard server did not start")
            time.sleep(0.02)
        host, port = self.server.servers[0].sockets[0].getsockname()[:2]
        self.url = f"http://{host}:{port}"
        return self

    def __exit__(self, *exc: Any) -> None:
        self.server.should_exit = True
        self.thread.join(15)
        self.sock.close()
