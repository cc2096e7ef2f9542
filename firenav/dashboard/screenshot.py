"""A screenshot of the dashboard during a live incident, taken in headless Chromium (for docs/DASHBOARD.md).

    python -m firenav.dashboard.screenshot --out docs/dashboard.png [--steps 40] [--par-at 32] [--size 1600x1000]

Runs a live incident on 127.0.0.1 (stepped by this script, so the picture is reproducible), opens the page in
Debian's chromium through Playwright (`executable_path`; no browser download), starts a roll call at `--par-at`
and saves the page after `--steps` simulated seconds.
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path


def main() -> None:
    from playwright.sync_api import sync_playwright

    from firenav.dashboard.app import BackgroundServer, ServerConfig, create_app
    from firenav.dashboard.incident import IncidentConfig, LiveIncident

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("docs/dashboard.png"))
    ap.add_argument("--plan", default="paper")
    ap.add_argument("--firefighters", type=int, default=4)
    ap.add_argument("--coverage", type=float, default=0.2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--par-at", type=int, default=32)
    ap.add_argument(
        "--size", default="1600x1000", help="viewport WIDTHxHEIGHT (legibility checks: 1024x768, 1920x1080)"
    )
    ap.add_argument("--full-page", action=argparse.BooleanOptionalAction, default=True)
    ap.add_argument("--chromium", default=shutil.which("chromium") or "/usr/lib/chromium/chromium")
    args = ap.parse_args()
    inc = LiveIncident(
        IncidentConfig(plan=args.plan, firefighters=args.firefighters, coverage=args.coverage, seed=args.seed)
    )
    app = create_app(ServerConfig(incident=inc, rate_hz=0))
    server = app.state.server
    with BackgroundServer(app) as srv, sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=args.chromium, headless=True, args=["--no-sandbox"])
        w, h = (int(x) for x in args.size.lower().split("x"))
        page = browser.new_page(viewport={"width": w, "height": h}, device_scale_factor=1)
        page.goto(srv.url + "/")
        page.wait_for_function("() => document.body.dataset.seq !== undefined")
        for t in range(args.steps):
            if t == args.par_at:
                page.click("#par")
                page.wait_for_function("() => document.getElementById('parstatus').dataset.parId === '1'")
            server.advance(1)
        page.wait_for_function("s => document.body.dataset.seq === String(s)", arg=inc.seq)
        args.out.parent.mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(args.out), full_page=args.full_page)
        browser.close()
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
