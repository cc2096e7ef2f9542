"""The incident commander's dashboard: messages, the live incident, replays, the hub and the server's security.

Browser tests (the page in headless Chromium) are in test_dashboard_browser.py."""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("fastapi")
websockets_sync = pytest.importorskip("websockets.sync.client")

from fastapi.testclient import TestClient  # noqa: E402
from starlette.websockets import WebSocketDisconnect  # noqa: E402
from websockets.exceptions import ConnectionClosed  # noqa: E402

from firenav.assist.schema import CueKind, ErrorReport  # noqa: E402
from firenav.dashboard.app import BackgroundServer, ServerConfig, check_bind, create_app  # noqa: E402
from firenav.dashboard.incident import IncidentConfig, LiveIncident, person_status  # noqa: E402
from firenav.dashboard.messages import (  # noqa: E402
    MAX_CLIENT_MESSAGE_BYTES,
    Frame,
    Ping,
    ReplayRequest,
    Status,
    decode_burn,
    encode_layers,
    layout_of,
    parse_client_message,
)
from firenav.dashboard.replay import Recorder, ReplayCatalog, ReplayError  # noqa: E402
from firenav.fire.kernels import BURNING  # noqa: E402
from firenav.fire.scenario import fire_rollout  # noqa: E402

DATA = Path(__file__).parent / "data"
TOKEN = "s3cret-token-for-tests"


@pytest.fixture(scope="module")
def incident() -> LiveIncident:
    return LiveIncident(IncidentConfig(plan="tiny", firefighters=2, coverage=0.1, seed=3))


def record_incident(folder: Path, name: str = "drill", steps: int = 12, seed: int = 5) -> Path:
    inc = LiveIncident(IncidentConfig(plan="tiny", firefighters=2, coverage=0.1, seed=seed))
    rec = Recorder(folder, name, layout_of(inc.building), {"title": "drill"})
    rec.write(inc.frame().model_dump_json())
    for _ in range(steps):
        inc.step()
        rec.write(inc.frame().model_dump_json())
    return rec.close()


# --- messages ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "text, error, field",
    [
        ("{not json", "invalid_json", None),
        ("[1, 2]", "invalid_request", None),
        ('{"type": "launch"}', "invalid_request", None),
        ('{"type": "seek", "step": -4}', "invalid_request", "seek.step"),
        ('{"type": "speed", "value": 64}', "invalid_request", "speed.value"),
        ('{"type": "par", "extra": 1}', "invalid_request", "par.extra"),
        ('{"type": "replay", "id": "../../etc/passwd"}', "invalid_request", "replay.id"),
        (b"\x00\x01", "invalid_request", None),
    ],
)
def test_bad_client_messages_name_what_is_wrong(text, error, field):
    rep = parse_client_message(text)
    assert isinstance(rep, ErrorReport)
    assert rep.error == error
    assert rep.field == field


def test_oversized_message_refused_and_good_ones_parse():
    big = json.dumps({"type": "ping", "id": 1, "pad": "x" * MAX_CLIENT_MESSAGE_BYTES})
    rep = parse_client_message(big)
    assert isinstance(rep, ErrorReport) and "over the limit" in rep.message
    assert isinstance(parse_client_message('{"type": "ping", "id": 7}'), Ping)
    assert isinstance(parse_client_message('{"type": "replay", "id": "rec:drill"}'), ReplayRequest)


def test_fire_layers_round_trip(incident):
    layers = encode_layers(incident.burn, incident.temp, incident.smoke, incident.coverage_now)
    np.testing.assert_array_equal(decode_burn(layers, incident.building.shape), incident.burn)
    import base64

    heat = np.frombuffer(base64.b64decode(layers.heat), np.uint8).reshape(incident.building.shape)
    back = 20.0 + heat * (830.0 / 255.0)
    assert np.abs(back - np.clip(incident.temp, 20, 850)).max() <= 830.0 / 255.0 / 2 + 1e-3


# --- the live incident -------------------------------------------------------------------------------------


def test_incident_fire_is_the_simulators_fire_and_people_stay_on_walkable_cells():
    inc = LiveIncident(IncidentConfig(plan="paper", firefighters=3, coverage=0.2, seed=1))
    steps = 40
    ref = fire_rollout(inc.kind, float(inc.building.cell_m), inc.lead_spec, inc.scenario, steps)
    walk = inc.building.walkable
    for t in range(steps):
        np.testing.assert_array_equal(inc.burn, ref.burn[t], err_msg=f"fire differs at step {t}")
        for p in inc.people:
            f, r, c, _ = inc.graph.pose(p.state)
            assert walk[f, r, c]
            if p.outcome == "burnt":
                assert ref.burn[t][f, r, c] == BURNING or ref.burn[max(t - 1, 0)][f, r, c] == BURNING
        fr = inc.frame()
        assert [s.id for s in fr.firefighters] == ["FF1", "FF2", "FF3"]
        assert all(s.guidance is not None for s in fr.firefighters if s.outcome is None)
        inc.step()


def test_incident_is_deterministic_in_its_seed():
    def run() -> list[str]:
        inc = LiveIncident(IncidentConfig(plan="tiny", firefighters=2, coverage=0.1, seed=11))
        out = []
        for _ in range(15):
            inc.step()
            d = json.loads(inc.frame().model_dump_json())
            d.pop("made_at")
            out.append(json.dumps(d, sort_keys=True))
        return out

    assert run() == run()


def test_people_reach_targets_then_leave_and_incident_restarts():
    inc = LiveIncident(IncidentConfig(plan="tiny", firefighters=2, coverage=0.0, seed=2, hold_s=3.0))
    seen = set()
    for _ in range(200):
        inc.step()
        seen |= {inc.status_of(p) for p in inc.people}
        if inc.finished:
            break
    assert inc.finished
    assert [p.outcome for p in inc.people] == ["out", "out"]  # no fire: everybody gets in and out
    assert Status.ARRIVED in seen and Status.OUT in seen
    for _ in range(4):
        inc.step()
    assert inc.incident == 1 and not inc.finished and all(p.outcome is None for p in inc.people)


def test_roll_call_counts_who_answered_and_never_the_down():
    from firenav.assist.person import HumanLimits

    inc = LiveIncident(
        IncidentConfig(plan="tiny", firefighters=3, coverage=0.1, seed=4, limits=HumanLimits(p_miss=0.0))
    )
    inc.step()
    inc.people[2].outcome = "incapacitated"  # down: cannot answer
    par = inc.start_par()
    assert par.asked == ["FF1", "FF2", "FF3"] and par.missing == par.asked and not par.complete
    for _ in range(12):
        inc.step()
    par = inc.par_status()
    assert set(par.confirmed) == {"FF1", "FF2"} and par.missing == ["FF3"] and par.complete
    lo, hi = inc.config.par_delay_s
    assert all(lo <= t - par.started_s <= hi + inc.config.limits.reaction_s + 1 for t in par.confirmed.values())
    assert "Chen is down" in (par.recommended or "")  # a person down calls for a new roll call (NFPA 1561)
    inc.start_par()
    inc.step()
    assert inc.par_status().recommended is None  # once


def test_status_from_guidance():
    assert person_status("burnt", None, False) == Status.MAYDAY
    assert person_status("out", None, False) == Status.OUT
    inc = LiveIncident(IncidentConfig(plan="tiny", firefighters=1, coverage=0.0, seed=0))
    g = inc.people[0].guidance.model_copy()
    assert person_status(None, g, False) == Status.OK
    assert person_status(None, g.model_copy(update={"cue": CueKind.MAYDAY}), False) == Status.MAYDAY
    assert person_status(None, g.model_copy(update={"alarm": True}), False) == Status.LOW_AIR
    assert person_status(None, g.model_copy(update={"cue": CueKind.STOP, "route": []}), False) == Status.NO_ROUTE


def test_bad_incident_settings_are_refused():
    with pytest.raises(ValueError, match="firefighters"):
        IncidentConfig(firefighters=0)
    with pytest.raises(ValueError, match="knowledge"):
        IncidentConfig(knowledge="future")


# --- replays -----------------------------------------------------------------------------------------------


def test_recording_round_trip_and_catalog(tmp_path):
    path = record_incident(tmp_path, steps=6)
    assert path.name == "drill.jsonl" and not (tmp_path / "drill.jsonl.part").exists()
    cat = ReplayCatalog(tmp_path)
    assert [e.id for e in cat.entries()] == ["rec:drill"]
    rep = cat.load("rec:drill")
    frames = [Frame.model_validate_json(f) for f in rep.frames]
    assert [f.step for f in frames] == list(range(7)) and [f.seq for f in frames] == list(range(7))
    assert {f.source for f in frames} == {"rec:drill"}


def test_benchmark_episode_replay_reproduces_the_record(tmp_path):
    shutil.copytree(DATA / "dashboard_bench", tmp_path / "tinyrun")
    cat = ReplayCatalog(tmp_path)
    ids = [e.id for e in cat.entries()]
    assert ids == ["bench:tinyrun:0", "bench:tinyrun:1"]
    rec = json.loads((tmp_path / "tinyrun" / "episodes.jsonl").read_text().splitlines()[1])
    rep = cat.load("bench:tinyrun:1")
    assert "reproduced" in rep.note, rep.note
    frames = [Frame.model_validate_json(f) for f in rep.frames]
    assert len(frames) == rec["steps"] + 1
    first, last = frames[0].firefighters[0], frames[-1].firefighters[0]
    assert first.track[0] == tuple(rec["start"]) and last.track[-1] == tuple(rec["target"])
    assert last.outcome == rec["outcome"] == "success"


def test_replays_refuse_paths_outside_the_folder(tmp_path):
    inside = tmp_path / "replays"
    inside.mkdir()
    record_incident(tmp_path, name="secret", steps=1)  # next to the folder, not in it
    (inside / "link.jsonl").symlink_to(tmp_path / "secret.jsonl")
    cat = ReplayCatalog(inside)
    for bad in [
        "../secret",
        "rec:../secret",
        "rec:..%2Fsecret",
        "/etc/passwd",
        "rec:/etc/passwd",
        "bench:..:0",
        "rec:link",
        "bench:x/../..:0",
        "",
    ]:
        with pytest.raises(ReplayError):
            cat.load(bad)
    with pytest.raises(ReplayError, match="outside"):
        cat.load("rec:link")


def test_damaged_recording_is_refused_with_the_line(tmp_path):
    path = record_incident(tmp_path, steps=3)
    lines = path.read_text().splitlines()
    lines[2] = lines[2].replace('"seq"', '"seqq"')
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(ReplayError, match="line 3"):
        ReplayCatalog(tmp_path).load("rec:drill")


# --- the server: binding and tokens ------------------------------------------------------------------------


def test_binding_off_loopback_needs_a_token():
    check_bind("127.0.0.1", None)
    check_bind("::1", None)
    check_bind("localhost", None)
    for host in ("0.0.0.0", "192.168.1.10", "::"):
        with pytest.raises(ValueError, match="token"):
            check_bind(host, None)
    check_bind("0.0.0.0", TOKEN)
    with pytest.raises(ValueError, match="8 characters"):
        check_bind("0.0.0.0", "short")


def test_serve_refuses_public_bind_without_token(monkeypatch):
    from typer.testing import CliRunner

    from firenav.cli import app

    monkeypatch.delenv("FIRENAV_DASHBOARD_TOKEN", raising=False)
    res = CliRunner().invoke(app, ["serve", "--host", "0.0.0.0", "--live", "1", "--plan", "tiny"])
    assert res.exit_code != 0 and "token" in res.output


def test_token_required_on_http_and_websocket(tmp_path):
    record_incident(tmp_path)
    inc = LiveIncident(IncidentConfig(plan="tiny", firefighters=1, coverage=0.1, seed=0))
    app = create_app(ServerConfig(incident=inc, rate_hz=0, replays=tmp_path, token=TOKEN))
    with TestClient(app, base_url="http://127.0.0.1") as client:
        for path in ("/", "/static/app.js", "/api/catalog", "/api/state", "/api/replays/rec:drill"):
            assert client.get(path).status_code == 401, path
            assert client.get(path, headers={"Authorization": "Bearer wrong-token-123"}).status_code == 401
            assert client.get(path, headers={"Authorization": f"Bearer {TOKEN}"}).status_code == 200, path
        with pytest.raises(WebSocketDisconnect) as exc:
            with client.websocket_connect("ws://127.0.0.1/ws") as ws:
                ws.receive_text()
        assert exc.value.code == 1008
        with pytest.raises(WebSocketDisconnect):
            with client.websocket_connect("ws://127.0.0.1/ws?token=wrong-token-123") as ws:
                ws.receive_text()
        with client.websocket_connect(f"ws://127.0.0.1/ws?token={TOKEN}") as ws:
            assert json.loads(ws.receive_text())["type"] == "hello"
    with TestClient(
        app, base_url="http://127.0.0.1"
    ) as client:  # the page's first load sets the cookie its modules and socket then carry
        r = client.get(f"/?token={TOKEN}")
        assert r.status_code == 200 and "firenav_token" in r.headers.get("set-cookie", "")
        assert "httponly" in r.headers["set-cookie"].lower() and "samesite=strict" in r.headers["set-cookie"].lower()
        assert client.get("/static/map.js").status_code == 200
        with client.websocket_connect("ws://127.0.0.1/ws") as ws:
            assert json.loads(ws.receive_text())["type"] == "hello"


def test_no_token_on_loopback_and_cross_origin_socket_refused():
    inc = LiveIncident(IncidentConfig(plan="tiny", firefighters=1, coverage=0.1, seed=0))
    app = create_app(ServerConfig(incident=inc, rate_hz=0))
    with TestClient(app, base_url="http://127.0.0.1") as client:
        assert client.get("/").status_code == 200
        assert client.get("/static/../app.py").status_code == 404
        assert client.get("/api/replays/..%2F..%2Fetc%2Fpasswd").status_code == 404
        with pytest.raises(WebSocketDisconnect) as exc:
            with client.websocket_connect("ws://127.0.0.1/ws", headers={"Origin": "http://evil.example"}) as ws:
                ws.receive_text()
        assert exc.value.code == 1008


# --- the hub under a real server ------------------------------------------------------------------------------


def _drain(ws, seconds: float) -> list[dict]:
    out, end = [], time.monotonic() + seconds
    while time.monotonic() < end:
        try:
            m = json.loads(ws.recv(timeout=max(end - time.monotonic(), 0.01)))
            m["_t"] = time.time()
            out.append(m)
        except TimeoutError:
            break
    return out


def _until(ws, pred, seconds: float = 10.0) -> dict:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        m = json.loads(ws.recv(timeout=max(end - time.monotonic(), 0.01)))
        if pred(m):
            return m
    raise AssertionError("message not received")


def test_bad_and_oversized_messages_rejected_without_dropping_others(tmp_path):
    record_incident(tmp_path)
    inc = LiveIncident(IncidentConfig(plan="tiny", firefighters=2, coverage=0.1, seed=0))
    with BackgroundServer(create_app(ServerConfig(incident=inc, rate_hz=20, replays=tmp_path))) as srv:
        url = srv.url.replace("http", "ws") + "/ws"
        with websockets_sync.connect(url) as bad, websockets_sync.connect(url) as good:
            _until(good, lambda m: m["type"] == "frame")
            for msg in [
                "{oops",
                '{"type": "seek", "step": "far"}',
                json.dumps({"type": "ping", "id": 1, "pad": "x" * 10_000}),
                b"\x00binary",
                '{"type": "replay", "id": "rec:../../etc/passwd"}',
                '{"type": "replay", "id": "rec:nothere"}',
            ]:
                bad.send(msg)
                err = _until(bad, lambda m: m["type"] == "error")
                assert err["report"]["error"] in ("invalid_json", "invalid_request")
            bad.send('{"type": "ping", "id": 42}')
            assert _until(bad, lambda m: m["type"] == "pong")["id"] == 42  # still served
            seqs = [m["seq"] for m in _drain(good, 1.0) if m["type"] == "frame"]
            assert len(seqs) >= 8  # ~20 a second kept coming to the other client
            with pytest.raises(ConnectionClosed):  # past the transport limit (64 KiB) the offender is cut off ...
                bad.send("x" * 70_000)
                _drain(bad, 1.0)
                bad.send('{"type": "ping", "id": 1}')
                _until(bad, lambda m: m["type"] == "pong", 2.0)
            seqs = [m["seq"] for m in _drain(good, 1.0) if m["type"] == "frame"]
            assert len(seqs) >= 8  # ... and the others are not


@pytest.mark.timing  # wall-clock bound: run alone, not beside another test worker
def test_slow_client_does_not_stall_the_others():
    import socket

    inc = LiveIncident(IncidentConfig(plan="paper", firefighters=4, coverage=0.2, seed=0))
    app = create_app(ServerConfig(incident=inc, rate_hz=25))
    with BackgroundServer(app, send_buffer=8192) as srv:
        url = srv.url.replace("http", "ws") + "/ws"
        host, port = srv.url.rsplit("/", 1)[-1].split(":")
        sock = socket.socket()
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)  # a tiny window: the server's sends back up
        sock.connect((host, int(port)))
        server = app.state.server
        with (
            websockets_sync.connect(url, sock=sock, max_queue=1, close_timeout=0.5) as slow,
            websockets_sync.connect(url, close_timeout=0.5) as fast,
        ):
            slow.recv(timeout=5)  # then never read again
            _until(fast, lambda m: m["type"] == "frame")
            t0 = time.monotonic()
            frames = [m for m in _drain(fast, 3.0) if m["type"] == "frame"]
            took = time.monotonic() - t0
            lat = [m["_t"] - m["made_at"] for m in frames]
            assert len(frames) >= 0.7 * 25 * took, (len(frames), took)
            assert frames[-1]["seq"] - frames[0]["seq"] + 1 - len(frames) <= 0.05 * len(frames)  # few drops
            assert np.percentile(lat, 99) < 0.5
            clients = sorted(server.hub.clients.values(), key=lambda c: c.stats.frames_superseded)
            assert clients[-1].stats.frames_superseded > 20  # latest state wins for the slow one ...
            assert clients[0].stats.frames_superseded <= 0.05 * clients[0].stats.frames_sent  # ... not the fast one
