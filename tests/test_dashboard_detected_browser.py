"""The "detected" layer in a real browser (headless Chromium, as tests/test_dashboard_browser.py drives it)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("torch")
playwright_sync = pytest.importorskip("playwright.sync_api", reason="playwright for Python is not installed")

from firenav.dashboard.app import BackgroundServer, ServerConfig, create_app  # noqa: E402
from firenav.dashboard.detected import decode_detected  # noqa: E402
from firenav.dashboard.incident import IncidentConfig, LiveIncident  # noqa: E402
from firenav.sensors.semantic_classes import SEMANTIC_CLASSES  # noqa: E402


def _chromium() -> str | None:
    import os
    import shutil
    from pathlib import Path

    for cand in (os.environ.get("FIRENAV_CHROMIUM"), "/usr/lib/chromium/chromium", shutil.which("chromium")):
        if cand and Path(cand).exists():
            return cand
    return None


CHROMIUM = _chromium()


def wait_seq(page, seq: int) -> None:
    page.wait_for_function("s => document.body.dataset.seq === String(s)", arg=seq, timeout=10_000)


def canvas_pixels(page) -> tuple[int, list[np.ndarray], int]:
    """(seq drawn, RGBA per floor canvas, cell px), as tests/test_dashboard_browser.py reads them."""
    import base64
    import io

    import imageio.v3 as iio

    out = page.evaluate("""() => ({ seq: window.firenav.state.frame.seq, cell: window.firenav.map.cell,
                                     png: window.firenav.map.canvases.map(cv => cv.toDataURL('image/png')) })""")
    imgs = [iio.imread(io.BytesIO(base64.b64decode(u.split(",", 1)[1]))) for u in out["png"]]
    return out["seq"], imgs, int(out["cell"])


pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed")


def test_detected_layer_outlines_the_walls_the_camera_mapped():
    inc = LiveIncident(IncidentConfig(plan="tiny", firefighters=1, coverage=0.1, seed=3, detections=True))
    app = create_app(ServerConfig(incident=inc, rate_hz=0))
    colour = np.array([74, 163, 255])  # FF1's colour (CREW_COLOURS[0])
    with playwright_sync.sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=CHROMIUM, headless=True, args=["--no-sandbox"])
        with BackgroundServer(app) as srv:
            page = b.new_page(viewport={"width": 1200, "height": 900})
            errors: list[str] = []
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(srv.url + "/")
            app.state.server.advance(5)
            wait_seq(page, inc.seq)
            shown = page.evaluate("() => window.firenav.state.frame.firefighters[0].detected")
            walls = np.argwhere(decode_detected(shown, inc.building.kind.shape) == SEMANTIC_CLASSES["wall"])
            assert len(walls) >= 5

            def outlined_share() -> float:
                _, imgs, s = canvas_pixels(page)
                hit = 0
                for f, r, c in walls:
                    patch = imgs[f][r * s : (r + 1) * s, c * s : (c + 1) * s, :3].astype(int)
                    hit += bool(np.any(np.all(np.abs(patch - colour) <= 30, axis=-1)))
                return hit / len(walls)

            off = outlined_share()
            page.check("#layer-detected")
            wait_seq(page, inc.seq)
            on = outlined_share()
            assert on >= 0.8 and off <= 0.3, (on, off)
            assert not errors
            page.close()
        b.close()
