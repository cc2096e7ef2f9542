"""The dashboard page in a real browser: headless Chromium (Debian's `chromium`, which .ci/run installs) driven
by Playwright for Python through `executable_path` (Playwright's own browser downloads are never used).

One server for the module: a live incident on the paper building stepped by the test (`rate_hz` 0, so the
page and the simulator can be compared at a known step) plus a folder with one recorded run for the replay."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pytest

playwright_sync = pytest.importorskip("playwright.sync_api", reason="playwright for Python is not installed")

from firenav.dashboard.app import BackgroundServer, ServerConfig, create_app  # noqa: E402
from firenav.dashboard.incident import IncidentConfig, LiveIncident  # noqa: E402
from firenav.dashboard.messages import Frame, layout_of  # noqa: E402
from firenav.dashboard.replay import Recorder  # noqa: E402
from firenav.fire.kernels import BURNING  # noqa: E402


def find_chromium() -> str | None:
    for cand in (
        os.environ.get("FIRENAV_CHROMIUM"),
        "/usr/lib/chromium/chromium",
        shutil.which("chromium"),
        shutil.which("chromium-browser"),
    ):
        if cand and Path(cand).exists():
            return cand
    return None


CHROMIUM = find_chromium()
pytestmark = pytest.mark.skipif(
    CHROMIUM is None, reason="Debian's chromium is not installed (apt-get install chromium; .ci/run does this)"
)
FIRE = (255, 59, 0)


@pytest.fixture(scope="module")
def browser():
    with playwright_sync.sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=CHROMIUM, headless=True, args=["--no-sandbox"])
        yield b
        b.close()


@pytest.fixture(scope="module")
def setup(tmp_path_factory, browser):
    folder = tmp_path_factory.mktemp("replays")
    rec_inc = LiveIncident(IncidentConfig(plan="tiny", firefighters=2, coverage=0.1, seed=5))
    rec = Recorder(folder, "drill", layout_of(rec_inc.building), {"title": "drill"})
    recorded = []
    for _ in range(20):
        fr = rec_inc.frame().model_dump_json()
        rec.write(fr)
        recorded.append(Frame.model_validate_json(fr))
        rec_inc.step()
    rec.close()
    inc = LiveIncident(IncidentConfig(plan="paper", firefighters=3, coverage=0.2, seed=0))
    app = create_app(ServerConfig(incident=inc, rate_hz=0, replays=folder))
    with BackgroundServer(app) as srv:
        page = browser.new_page(viewport={"width": 1500, "height": 950})
        errors: list[str] = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(srv.url + "/")
        yield {"page": page, "server": app.state.server, "incident": inc, "recorded": recorded, "errors": errors}
        page.close()


def wait_seq(page, seq: int) -> None:
    page.wait_for_function("s => document.body.dataset.seq === String(s)", arg=seq, timeout=10_000)


def canvas_pixels(page) -> tuple[int, list[np.ndarray], float]:
    """(seq drawn, RGBA per floor canvas, cell px), read in one synchronous evaluation (no redraw between)."""
    import base64
    import io

    import imageio.v3 as iio

    out = page.evaluate("""() => ({ seq: window.firenav.state.frame.seq, cell: window.firenav.map.cell,
                                     png: window.firenav.map.canvases.map(cv => cv.toDataURL('image/png')) })""")
    imgs = [iio.imread(io.BytesIO(base64.b64decode(u.split(",", 1)[1]))) for u in out["png"]]
    return out["seq"], imgs, out["cell"]


def test_map_draws_fire_where_the_simulator_says(setup):
    page, server, inc = setup["page"], setup["server"], setup["incident"]
    server.advance(3)
    wait_seq(page, inc.seq)
    seq, imgs, s = canvas_pixels(page)
    assert seq == inc.seq
    burning = inc.burn == BURNING
    assert burning.sum() > 20
    F, H, W = burning.shape
    rows, cols = np.mgrid[0:H, 0:W]
    hits = misses = false_fire = 0
    for f in range(F):
        px = imgs[f][(rows * s + s // 2), (cols * s + s // 2), :3].astype(int)
        is_fire = np.all(np.abs(px - np.array(FIRE)) <= 6, axis=-1)
        hits += int((is_fire & burning[f]).sum())
        misses += int((~is_fire & burning[f]).sum())
        false_fire += int((is_fire & ~burning[f]).sum())
    assert hits >= 0.9 * (hits + misses), (hits, misses)  # a marker or route may cover a few burning cells
    assert false_fire == 0
    assert not setup["errors"]


def test_marker_moves_between_two_updates(setup):
    page, server, inc = setup["page"], setup["server"], setup["incident"]

    def where() -> dict:
        return page.evaluate("() => window.firenav.state.frame.firefighters.find(f => f.id === 'FF1').position")

    wait_seq(page, inc.seq)
    before = where()
    for _ in range(25):
        server.advance(1)
        wait_seq(page, inc.seq)
        after = where()
        moved = abs(after["x_m"] - before["x_m"]) + abs(after["y_m"] - before["y_m"])
        if after["floor"] == before["floor"] and moved > 2.5:
            break
    else:
        pytest.fail("FF1 did not move 3 m in 25 updates")
    p = next(pp for pp in inc.people if pp.id == "FF1")
    f, r, c, _ = inc.graph.pose(p.state)
    assert after["floor"] == f and int(after["x_m"]) == c and int(after["y_m"]) == r  # the page shows the server's
    _, imgs, s = canvas_pixels(page)
    colour = np.array([74, 163, 255])  # FF1's marker colour (CREW_COLOURS[0])

    def marker_at(pos: dict) -> bool:
        img = imgs[pos["floor"]]
        x, y = pos["x_m"] * s, pos["y_m"] * s
        patch = img[int(y - s * 0.3) : int(y + s * 0.3) + 1, int(x - s * 0.3) : int(x + s * 0.3) + 1, :3].astype(int)
        return bool(np.any(np.all(np.abs(patch - colour) <= 8, axis=-1)))

    assert marker_at(after)
    assert not marker_at(before)


def test_roll_call_round_trips(setup):
    page, server, inc = setup["page"], setup["server"], setup["incident"]
    page.click("#par")
    page.wait_for_function("() => document.getElementById('parstatus').dataset.parId === '1'", timeout=10_000)
    assert inc.par is not None and inc.par.par_id == 1
    assert page.inner_text("#par-count") == f"0/{len(inc.people)}"
    for _ in range(20):
        server.advance(1)
        if inc.par.complete:
            break
    assert inc.par.complete
    n = len(inc.par.confirmed)
    assert n >= 1
    page.wait_for_function(
        "t => document.getElementById('par-count').textContent === t", arg=f"{n}/{len(inc.people)}", timeout=10_000
    )
    cards = page.locator(".parmark.yes").count()
    assert cards == n
    for ff in inc.par.missing:
        assert page.locator(f'.card[data-id="{ff}"] .parmark.no').count() == 1


def test_replay_slider_seeks(setup):
    page, recorded = setup["page"], setup["recorded"]
    page.select_option("#source", "rec:drill")
    page.wait_for_function("() => !document.getElementById('replaybar').classList.contains('hidden')", timeout=15_000)
    wait_seq(page, 0)
    assert page.get_attribute("#slider", "max") == str(len(recorded) - 1)
    page.locator("#slider").fill("13")
    wait_seq(page, 13)
    shown = page.evaluate("() => window.firenav.state.frame")
    want = recorded[13]
    assert shown["step"] == want.step and shown["time_s"] == want.time_s
    assert [f["position"] for f in shown["firefighters"]] == [f.position.model_dump() for f in want.firefighters]
    assert page.inner_text("#clock") == f"00:{int(want.time_s):02d}"
    page.select_option("#source", "live")
    page.wait_for_function("() => document.getElementById('replaybar').classList.contains('hidden')")
    assert not setup["errors"]


def test_page_with_a_token_loads_and_connects(browser):
    token = "browser-token-1234"
    inc = LiveIncident(IncidentConfig(plan="tiny", firefighters=1, coverage=0.1, seed=0))
    app = create_app(ServerConfig(incident=inc, rate_hz=0, token=token))
    with BackgroundServer(app) as srv:
        page = browser.new_context().new_page()  # a fresh context: no cookie from other tests
        assert page.goto(srv.url + "/").status == 401
        page.goto(srv.url + f"/?token={token}")  # modules and the socket then ride on the HttpOnly cookie
        page.wait_for_function("() => document.getElementById('conn').textContent === 'connected'", timeout=10_000)
        wait_seq(page, inc.seq)
        page.context.close()


# --- issue 26: danger shown, DNS rebinding refused, deep messages answered -----------------------------------------


def test_heat_dose_of_90_percent_shows_danger(browser, tmp_path):
    from firenav.dashboard.incident import person_status

    inc = LiveIncident(IncidentConfig(plan="tiny", firefighters=2, coverage=0.1, seed=5))
    rec = Recorder(tmp_path, "hot", layout_of(inc.building), {"title": "hot"})
    for _ in range(3):
        fr = inc.frame()
        ff = fr.firefighters[0]
        ff.guidance = ff.guidance.model_copy(update={"heat_dose": 0.9})
        ff.status = person_status(None, ff.guidance, False)  # the server's rule, as a live frame would carry it
        rec.write(fr.model_dump_json())
        inc.step()
    rec.close()
    app = create_app(ServerConfig(rate_hz=0, replays=tmp_path))
    with BackgroundServer(app) as srv:
        page = browser.new_page(viewport={"width": 1024, "height": 768})
        page.goto(srv.url + "/")
        wait_seq(page, 0)
        card = page.locator(f'.card[data-id="{ff.id}"]')
        assert card.get_attribute("data-status") == "danger"
        assert card.locator(".badge").inner_text().strip().upper() == "DANGER"
        assert "alert" in (card.get_attribute("class") or "")
        assert "DANGER" in page.inner_text("#banner") and "90 %" in page.inner_text("#banner")
        other = page.locator(f'.card[data-id="{fr.firefighters[1].id}"]')
        assert other.get_attribute("data-status") != "danger"
        assert "min" in other.locator(".airmin").inner_text()  # air as minutes left
        page.close()


def test_a_rebound_host_name_is_refused_by_the_browser_too(browser):
    inc = LiveIncident(IncidentConfig(plan="tiny", firefighters=1, coverage=0.1, seed=0))
    app = create_app(ServerConfig(incident=inc, rate_hz=0))
    with BackgroundServer(app) as srv:
        port = srv.url.rsplit(":", 1)[1]
        # evil.example resolves to this machine, as after DNS rebinding: the page is same-origin to itself
        b = browser.browser_type.launch(
            executable_path=CHROMIUM,
            headless=True,
            args=["--no-sandbox", "--host-resolver-rules=MAP evil.example 127.0.0.1"],
        )
        try:
            page = b.new_page()
            resp = page.goto(f"http://evil.example:{port}/")
            assert resp.status == 400 and "invalid_host" in page.content()
            ok = page.goto(f"http://localhost:{port}/")
            assert ok.status == 200
            page.wait_for_function("() => document.getElementById('conn').textContent === 'connected'", timeout=10_000)
            # a socket opened to the rebound name is refused as well (from a blank page: the dashboard's own CSP
            # would already stop its page from connecting there)
            page.goto("about:blank")
            closed = page.evaluate(
                """port => new Promise(res => { const ws = new WebSocket(`ws://evil.example:${port}/ws`);
                    ws.onmessage = () => res('message'); ws.onclose = e => res('closed ' + e.code);
                    setTimeout(() => res('timeout'), 8000); })""",
                port,
            )
            assert closed.startswith("closed"), closed
        finally:
            b.close()


def test_a_nested_message_gets_an_error_reply_and_the_socket_stays_open(setup):
    page = setup["page"]
    got = page.evaluate(
        """() => new Promise(res => {
            const ws = new WebSocket(`ws://${location.host}/ws`);
            const seen = [];
            ws.onopen = () => {
              ws.send('{"type":"ping","id":' + '['.repeat(990) + ']'.repeat(990) + '}');
              ws.send(JSON.stringify({ type: 'ping', id: 42 }));
            };
            ws.onmessage = ev => { const m = JSON.parse(ev.data); seen.push(m);
              if (m.type === 'pong') { res({ seen, open: ws.readyState === WebSocket.OPEN }); ws.close(); } };
            ws.onclose = e => res({ seen, open: false, code: e.code });
            setTimeout(() => res({ seen, open: ws.readyState === WebSocket.OPEN, timeout: true }), 10000);
        })"""
    )
    errors = [m for m in got["seen"] if m["type"] == "error"]
    assert errors and "nested deeper" in errors[0]["report"]["message"]
    assert got["open"] and got["seen"][-1] == {**got["seen"][-1], "type": "pong", "id": 42}
