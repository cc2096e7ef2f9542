"""The dashboard against a hostile web (issue 26): DNS rebinding (the Host check), deep JSON on the socket, the
security headers, HEAD, and the status thresholds of heat dose and air."""

from __future__ import annotations

import json

import pytest

pytest.importorskip("fastapi")

from fastapi.testclient import TestClient  # noqa: E402
from starlette.websockets import WebSocketDisconnect  # noqa: E402

from firenav.dashboard.app import ServerConfig, allowed_hosts, create_app, host_name  # noqa: E402
from firenav.dashboard.incident import IncidentConfig, LiveIncident, air_minutes, person_status  # noqa: E402
from firenav.dashboard.messages import DOSE_CAUTION, DOSE_DANGER, Status  # noqa: E402


@pytest.fixture(scope="module")
def app():
    inc = LiveIncident(IncidentConfig(plan="tiny", firefighters=1, coverage=0.1, seed=0))
    return create_app(ServerConfig(incident=inc, rate_hz=0, allowed_hosts=("commander.local",)))


def test_host_names_parse_and_the_allow_list_holds_loopback_and_the_given_ones():
    assert host_name("localhost:8765") == "localhost" and host_name("[::1]:8765") == "::1"
    assert host_name("Evil.Example:80") == "evil.example" and host_name("127.0.0.1") == "127.0.0.1"
    cfg = ServerConfig(bind_host="0.0.0.0", allowed_hosts=("ops.example",))
    assert allowed_hosts(cfg) == {"localhost", "127.0.0.1", "::1", "ops.example"}  # a wildcard bind adds nothing
    assert "192.168.1.5" in allowed_hosts(ServerConfig(bind_host="192.168.1.5"))


def test_a_foreign_host_is_refused_on_http_and_websocket(app):
    # DNS rebinding: evil.example resolves to 127.0.0.1, the page's requests carry its name and a matching Origin
    with TestClient(app, base_url="http://evil.example:8765") as client:
        r = client.get("/api/state", headers={"Origin": "http://evil.example:8765"})
        assert r.status_code == 400 and r.json()["error"] == "invalid_host"
        assert client.get("/").status_code == 400
        with pytest.raises(WebSocketDisconnect) as exc:
            with client.websocket_connect(
                "ws://evil.example:8765/ws", headers={"Origin": "http://evil.example:8765"}
            ) as ws:
                ws.receive_text()
        assert exc.value.code == 1008
    for base in ("http://localhost:8765", "http://127.0.0.1:8765", "http://[::1]:8765", "http://commander.local"):
        with TestClient(app, base_url=base) as client:
            assert client.get("/api/state").status_code == 200, base
            with client.websocket_connect(base.replace("http", "ws") + "/ws") as ws:  # (a relative URL: testserver)
                assert json.loads(ws.receive_text())["type"] == "hello"


def test_security_headers_and_head(app):
    with TestClient(app, base_url="http://127.0.0.1:8765") as client:
        for method in ("GET", "HEAD"):
            r = client.request(method, "/")
            assert r.status_code == 200, method
            csp = r.headers["content-security-policy"]
            assert "frame-ancestors 'none'" in csp and "script-src 'self'" in csp and "object-src 'none'" in csp
            assert "ws://127.0.0.1:8765" in csp  # the page's own socket, nothing else
            assert r.headers["x-frame-options"] == "DENY"
        assert client.head("/").content == b""
        refused = client.get("/", headers={"Host": "evil.example"})
        assert refused.headers["x-frame-options"] == "DENY"  # error answers carry the headers too


def test_deep_json_gets_an_error_reply_and_the_socket_stays_open(app):
    nested = '{"type":"ping","id":' + "[" * 990 + "]" * 990 + "}"  # ~2 KB: once dropped the socket silently
    with TestClient(app, base_url="http://127.0.0.1") as client:
        with client.websocket_connect("ws://127.0.0.1/ws") as ws:
            seen = []
            ws.send_text(nested)
            ws.send_text(json.dumps({"type": "ping", "id": 7}))
            while True:
                m = json.loads(ws.receive_text())
                seen.append(m)
                if m["type"] == "pong":
                    break
            errors = [m for m in seen if m["type"] == "error"]
            assert len(errors) == 1 and "nested deeper" in errors[0]["report"]["message"]
            assert seen[-1]["id"] == 7  # the same socket answered the next message


def test_status_follows_heat_dose_and_air():
    inc = LiveIncident(IncidentConfig(plan="tiny", firefighters=1, coverage=0.0, seed=0))
    g = inc.people[0].guidance.model_copy(update={"air_remaining": 0.9, "alarm": False})
    assert person_status(None, g, False) == Status.OK
    for dose, want in ((0.85, Status.DANGER), (0.97, Status.DANGER), (DOSE_DANGER, Status.DANGER),
                       (0.4, Status.CAUTION), (DOSE_CAUTION, Status.CAUTION), (0.2, Status.OK)):  # fmt: skip
        assert person_status(None, g.model_copy(update={"heat_dose": dose}), False) == want, dose
    assert person_status(None, g.model_copy(update={"air_remaining": 0.45}), False) == Status.CAUTION
    assert person_status(None, g.model_copy(update={"air_remaining": 0.3, "alarm": True}), False) == Status.LOW_AIR
    assert air_minutes(1.0) == 17.0 and air_minutes(0.5) == 8.5 and air_minutes(None) is None
    fr = inc.frame()
    assert fr.firefighters[0].air_min is not None and 0 < fr.firefighters[0].air_min <= 17.0


def test_cue_card_and_spoken_words_agree():
    """Every spoken cue names the step its card shows: a walk backwards is said as one (a card read "back out 1 m"
    above the words "In 2 metres, turn left")."""
    from firenav.assist.schema import CueKind

    inc = LiveIncident(IncidentConfig(plan="paper", firefighters=4, coverage=0.2, seed=0))
    said = {CueKind.BACK_OUT: 0, CueKind.FORWARD: 0}
    for _ in range(60):
        inc.step()
        for p in inc.people:
            g = p.guidance
            if p.outcome or g is None or not g.new or not g.spoken or g.cue != g.step.kind:
                continue
            words = g.spoken.lower()
            if g.step.kind == CueKind.BACK_OUT:
                said[CueKind.BACK_OUT] += 1
                assert words.startswith("back out"), g.spoken
            elif g.step.kind == CueKind.FORWARD:
                said[CueKind.FORWARD] += 1
                assert words.startswith(("forward", "in ")), g.spoken
    assert said[CueKind.FORWARD] > 0
