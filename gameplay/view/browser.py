"""Driving the viewer in a headless Chromium (the system browser, through Playwright): the browser
tests, the load-time measurement and the screenshots of docs/viewer.md.

    python -m gameplay.view.browser SITE [--measure N] [--screenshots DIR] [--episode I]
                                         [--episode-png FILE [--step S]]

No browser is downloaded: Playwright starts the system's ``chromium`` (``$CHROMIUM``, else
``/usr/bin/chromium`` or one on PATH).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

__all__ = [
    "find_chromium",
    "browser_problem",
    "launch",
    "page_url",
    "open_page",
    "measure",
    "screenshots",
    "episode_screenshot",
]

_CANDIDATES = ("/usr/bin/chromium", "/usr/bin/chromium-browser", "/usr/bin/google-chrome")


def find_chromium() -> str | None:
    """The system Chromium: ``$CHROMIUM``, a usual install path, or ``chromium`` on PATH."""
    env = os.environ.get("CHROMIUM")
    if env:
        return env if Path(env).is_file() else None
    for c in _CANDIDATES:
        if Path(c).is_file():
            return c
    for name in ("chromium", "chromium-browser", "google-chrome"):
        found = shutil.which(name)
        if found:
            return found
    return None


def browser_problem() -> str | None:
    """Why no browser can be driven here (None when one can)."""
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "the playwright package is not installed (pip install 'cvdn-gameplay[dev]')"
    if find_chromium() is None:
        return "no Chromium found (apt-get install chromium, or set $CHROMIUM to its executable)"
    return None


@contextmanager
def launch() -> Iterator[Any]:
    """A headless Chromium (a Playwright ``Browser``), closed on exit."""
    problem = browser_problem()
    if problem:
        raise RuntimeError(problem)
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        browser = pw.chromium.launch(
            executable_path=find_chromium(), headless=True, args=["--disable-gpu", "--no-sandbox"]
        )
        try:
            yield browser
        finally:
            browser.close()


def page_url(site: str | Path, page: str = "index.html", fragment: str = "") -> str:
    """The file:// URL of a page of the site (``fragment`` without its '#')."""
    url = (Path(site).resolve() / page).as_uri()
    return url + (f"#{fragment}" if fragment else "")


def open_page(browser: Any, url: str, errors: list[str] | None = None, **context: Any) -> Any:
    """A new page at ``url``, waited on until the viewer says it is ready; console errors and page
    errors are appended to ``errors``."""
    page = browser.new_page(**context)
    if errors is not None:
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(url)
    page.wait_for_selector("body[data-ready='1']", timeout=15000)
    return page


_TIMING = """() => {
  const nav = performance.getEntriesByType('navigation')[0];
  return {ready: window.VIEW.readyAt, dom: nav.domContentLoadedEventEnd, load: nav.loadEventEnd};
}"""


def measure(site: str | Path, runs: int = 5, episode: int = 0) -> dict[str, Any]:
    """Median load times (ms, a fresh page each run) of the index and of an episode page of ``site``:
    ``ready`` is when the page has drawn (the episode page after loading its house and episodes)."""
    out: dict[str, Any] = {"site": str(site), "runs": runs}
    with launch() as browser:
        out["browser"] = browser.version
        for name, url in (
            ("index", page_url(site)),
            ("episode", page_url(site, "episode.html", f"e={episode}")),
        ):
            times = []
            for _ in range(runs + 1):  # the first run warms the disk cache and is dropped
                page = open_page(browser, url)
                page.wait_for_load_state("load")
                times.append(page.evaluate(_TIMING))
                page.close()
            out[name] = {k: round(statistics.median(t[k] for t in times[1:]), 1) for k in times[0]}
    index = Path(site) / "data" / "index.js"
    out["index_js_kb"] = round(index.stat().st_size / 1024, 1) if index.is_file() else None
    return out


_VIEW = {"viewport": {"width": 1400, "height": 1100}, "device_scale_factor": 1}


def _episode_png(browser: Any, site: str | Path, path: Path, episode: int, step: int | None) -> Path:
    page = open_page(browser, page_url(site, "episode.html", f"e={episode}"), **_VIEW)
    n = int(page.get_attribute("#slider", "max") or 0)
    page.evaluate("(s) => VIEW.goto(s)", max(n * 2 // 3, 0) if step is None else min(step, n))
    page.screenshot(path=str(path), full_page=False)
    return path


def screenshots(site: str | Path, out_dir: str | Path, episode: int = 0) -> list[Path]:
    """PNG screenshots of the index (``viewer-tournament.png``) and of an episode, at a step in the
    middle of it (``viewer-episode.png``)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with launch() as browser:
        page = open_page(browser, page_url(site), **_VIEW)
        page.screenshot(path=str(out / "viewer-tournament.png"), full_page=False)
        return [
            out / "viewer-tournament.png",
            _episode_png(browser, site, out / "viewer-episode.png", episode, None),
        ]


def episode_screenshot(site: str | Path, path: str | Path, episode: int = 0, step: int | None = None) -> Path:
    """A PNG screenshot of one episode page at ``step`` (default: two thirds of the way)."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    with launch() as browser:
        return _episode_png(browser, site, Path(path), episode, step)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m gameplay.view.browser", description=__doc__.split("\n\n")[0])
    p.add_argument("site", help="a site written by `gameplay view`")
    p.add_argument("--measure", type=int, default=0, metavar="N", help="time N loads of each page")
    p.add_argument("--screenshots", default=None, metavar="DIR", help="write the two PNG screenshots here")
    p.add_argument("--episode", type=int, default=0, help="the episode shown (its index in the site)")
    p.add_argument(
        "--episode-png", default=None, metavar="FILE", help="write only the episode page's screenshot"
    )
    p.add_argument(
        "--step", type=int, default=None, help="the step of --episode-png (default: 2/3 of the way)"
    )
    args = p.parse_args(argv)
    problem = browser_problem()
    if problem:
        print(f"gameplay.view.browser: {problem}", file=sys.stderr)
        return 2
    if args.measure:
        print(json.dumps(measure(args.site, args.measure, args.episode), indent=2))
    if args.screenshots:
        for path in screenshots(args.site, args.screenshots, args.episode):
            print(path)
    if args.episode_png:
        print(episode_screenshot(args.site, args.episode_png, args.episode, args.step))
    return 0


if __name__ == "__main__":
    sys.exit(main())
