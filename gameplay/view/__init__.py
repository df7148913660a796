"""A static HTML viewer for episodes and tournaments (``gameplay view RECORDS --out DIR``).

:func:`build_site` writes a self-contained site (HTML, JS, CSS, no server, no CDN) that opens from
``file://``: the index page (leaderboard with CIs, plots, sortable and filterable episode table) loads
one small ``data/index.js``; the episode page loads its house and its (game, seed) group of episodes
lazily, as ``<script>`` files that call into a global (``VIEW.put``), since ``fetch()`` of local files
is refused under ``file://``. :mod:`gameplay.view.browser` drives a headless Chromium over it
(tests, load-time measurement, screenshots).
"""

from gameplay.view.build import SiteSummary, ViewError, build_site, read_data

__all__ = ["SiteSummary", "ViewError", "build_site", "read_data"]
