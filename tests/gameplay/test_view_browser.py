"""The viewer in a real browser: headless system Chromium driven by Playwright over file:// pages of a
small tournament made here. Skipped, with the reason, where no browser can be had."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from gameplay.record import EpisodeRecord
from gameplay.tournament import ResultStore, parse_spec, run_tournament, write_report
from gameplay.view import build_site, read_data
from gameplay.view.browser import browser_problem, launch, open_page, page_url

pytestmark = pytest.mark.skipif(browser_problem() is not None, reason=f"no browser: {browser_problem()}")

SPEC = """
name: browser-small
scenarios: [procedural:2]
seeds: 1
lineups:
  - {name: follower-every4, navigator: follower, asking: "every:4"}
  - {name: random, navigator: random, guide: random-answer}
"""


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[dict]]:
    """The site of a small tournament, and its rows (site episode i is row i)."""
    out = tmp_path_factory.mktemp("tournament")
    run_tournament(parse_spec(SPEC, source="browser.yaml"), out, progress=False)
    write_report(out, n_resamples=200)
    build_site(out, out / "view")
    with ResultStore.read(out) as store:
        rows = store.rows(["lineup", "game_id", "seed", "gp", "record"])
    return out / "view", rows


@pytest.fixture(scope="module")
def browser():
    with launch() as b:
        yield b


@pytest.fixture
def errors() -> list[str]:
    """Console and page errors of the test's pages: none are allowed."""
    seen: list[str] = []
    yield seen
    assert seen == []


def _with_questions(rows: list[dict]) -> int:
    """A follower episode with at least two exchanges and a few steps."""
    for i, r in enumerate(rows):
        rec = EpisodeRecord.from_dict(json.loads(r["record"]))
        if r["lineup"] == "follower-every4" and len(rec.ask_steps) >= 2 and len(rec.trajectory) > 5:
            return i
    raise AssertionError("no episode with questions")


def test_index_loads_with_leaderboard_plots_and_episodes(site, browser, errors) -> None:
    path, rows = site
    page = open_page(browser, page_url(path), errors)
    assert page.locator("#leaderboard tbody tr").count() == 2
    assert page.locator("#leaderboard tbody tr").first.locator("td").nth(1).inner_text() == "follower-every4"
    assert page.locator("#plots img").count() == 3
    page.wait_for_function(
        "[...document.querySelectorAll('#plots img')].every(i => i.complete && i.naturalWidth > 0)"
    )
    assert page.inner_text("#count") == f"{len(rows)} of {len(rows)} episodes"
    # filters: a lineup, then failures only
    page.select_option("#f-lineup", label="random")
    n_random = sum(r["lineup"] == "random" for r in rows)
    assert page.locator("#episodes tbody tr").count() == n_random
    page.select_option("#f-success", "1")
    assert page.locator("#episodes tbody tr").count() < n_random
    # sorting by GP, descending on the first click
    page.select_option("#f-success", "")
    page.select_option("#f-lineup", "")
    page.click("#episodes th:text-is('GP (m)')")
    first = page.locator("#episodes tbody tr").first.locator("td").nth(7).inner_text()
    assert float(first) == pytest.approx(max(r["gp"] for r in rows), abs=0.01)


def test_the_slider_and_arrow_keys_move_the_agent_to_each_step(site, browser, errors) -> None:
    path, rows = site
    i = _with_questions(rows)
    rec = EpisodeRecord.from_dict(json.loads(rows[i]["record"]))
    page = open_page(browser, page_url(path, "episode.html", f"e={i}"), errors)
    assert page.get_attribute("#slider", "max") == str(len(rec.trajectory) - 1)
    agent = page.locator("#p0 circle.agent")
    for step in [len(rec.trajectory) - 1, 0, 3, 1]:
        page.eval_on_selector(
            "#slider", "(s, v) => { s.value = String(v); s.dispatchEvent(new Event('input')); }", step
        )
        vp = rec.trajectory[step]
        assert agent.get_attribute("data-vp") == vp
        dot = page.locator(f"#p0 circle.vp[data-vp='{vp}']")
        assert (agent.get_attribute("cx"), agent.get_attribute("cy")) == (
            dot.get_attribute("cx"),
            dot.get_attribute("cy"),
        )
    page.focus("#slider")
    page.keyboard.press("ArrowRight")
    assert page.input_value("#slider") == "2" and agent.get_attribute("data-vp") == rec.trajectory[2]
    page.keyboard.press("End")
    assert agent.get_attribute("data-vp") == rec.trajectory[-1]
    page.keyboard.press("Home")
    assert agent.get_attribute("data-vp") == rec.trajectory[0]


def test_the_highlighted_utterance_follows_the_step(site, browser, errors) -> None:
    path, rows = site
    i = _with_questions(rows)
    rec = EpisodeRecord.from_dict(json.loads(rows[i]["record"]))
    page = open_page(browser, page_url(path, "episode.html", f"e={i}"), errors)
    assert page.locator("#p0 .ask-marker").count() == len(rec.ask_steps)
    for step in range(len(rec.trajectory)):
        page.evaluate("(s) => VIEW.goto(s)", step)
        at = max(u.step for u in rec.transcript if u.step <= step)
        expected = [u.text for u in rec.transcript if u.step == at]
        assert page.locator("#p0 li.utt.current .text").all_inner_texts() == expected
        # the current answer is selected and its look-ahead drawn, from where it was given
        assert page.locator("#p0 li.utt.selected").count() == 1
        look = page.locator("#p0 path.look").evaluate_all("ps => ps.map(p => p.getAttribute('d')).join('')")
        assert look.startswith("M") or rec.metrics["nav_error"] == 0
    # clicking an utterance goes to its step
    last = page.locator("#p0 li.utt.guide").nth(1)
    last.click()
    assert page.input_value("#slider") == str(rec.ask_steps[1])


def test_a_leaderboard_link_opens_the_right_episode(site, browser, errors) -> None:
    path, rows = site
    page = open_page(browser, page_url(path), errors)
    page.click("#leaderboard a.best[data-lineup='random']")
    page.wait_for_url("**/episode.html#e=*")
    page.wait_for_selector("body[data-ready='1']")
    i = int(page.url.rsplit("e=", 1)[1])
    best = max(r["gp"] for r in rows if r["lineup"] == "random")
    assert rows[i]["lineup"] == "random" and rows[i]["gp"] == pytest.approx(best)
    assert page.inner_text("#p0 .lineup-name") == "random"
    assert rows[i]["game_id"] in page.inner_text("#title")
    gp = page.inner_text("#p0 table.metrics tr[data-metric='GP (m)'] td")
    assert float(gp) == pytest.approx(best, abs=1e-3)


def test_two_lineups_side_by_side_on_the_same_game_and_seed(site, browser, errors) -> None:
    path, rows = site
    i = _with_questions(rows)
    page = open_page(browser, page_url(path, "episode.html", f"e={i}"), errors)
    page.select_option("#compare", label="random")
    page.wait_for_selector("#p1 circle.agent")
    j = int(page.get_attribute("#p1", "data-episode"))
    assert rows[j]["lineup"] == "random"
    assert (rows[j]["game_id"], rows[j]["seed"]) == (rows[i]["game_id"], rows[i]["seed"])
    recs = [EpisodeRecord.from_dict(json.loads(rows[k]["record"])) for k in (i, j)]
    page.evaluate("(s) => VIEW.goto(s)", 2)
    for n, rec in enumerate(recs):
        want = rec.trajectory[min(2, len(rec.trajectory) - 1)]
        assert page.get_attribute(f"#p{n} circle.agent", "data-vp") == want
    group = read_data(path, f"ep/{read_data(path, 'index')['rows'][i][4]}")
    assert set(group["episodes"]) == {str(i), str(j)}


@pytest.fixture(scope="module")
def blind_site(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[EpisodeRecord]]:
    """The site of blind-guide records with the random localizer (wrong beliefs), and the records."""
    from gameplay.cli import main

    out = tmp_path_factory.mktemp("blind")
    args = ["play", "--games", "procedural:3:1", "--guide-blind", "--localizer", "random"]
    assert main([*args, "--asking", "every:3", "--episodes", "3", "--out", str(out)]) == 0
    build_site(out, out / "view")
    recs = [EpisodeRecord.from_dict(json.loads(x)) for x in (out / "records.jsonl").read_text().splitlines()]
    return out / "view", recs


def test_the_blind_guides_belief_is_drawn_at_each_answer(blind_site, site, browser, errors) -> None:
    path, recs = blind_site
    i, rec = next((i, r) for i, r in enumerate(recs) if len(r.beliefs) >= 2)
    page = open_page(browser, page_url(path, "episode.html", f"e={i}"), errors)
    assert page.is_visible("#legend-belief")
    markers = page.locator("#p0 g.belief-marker")
    assert markers.count() == len(rec.beliefs)
    first, second = rec.beliefs[0], rec.beliefs[1]
    for step in (first.step, second.step - 1, second.step, len(rec.trajectory) - 1):
        page.evaluate("(s) => VIEW.goto(s)", step)
        shown = [b for b in rec.beliefs if b.step <= step]
        visible = page.locator("#p0 g.belief-marker:visible")
        # a marker at each believed viewpoint so far, with a line to where the navigator was then
        assert visible.evaluate_all("ms => ms.map(m => m.dataset.vp)") == [b.believed for b in shown]
        assert visible.evaluate_all("ms => ms.map(m => m.dataset.actual)") == [b.actual for b in shown]
        assert page.locator("#p0 path.belief-line:visible").count() >= sum(
            b.believed != b.actual for b in shown
        )
        # the current answer's belief stands out, at the believed viewpoint's dot
        cur = page.locator("#p0 g.belief-marker.current")
        assert cur.count() == 1 and cur.get_attribute("data-vp") == shown[-1].believed
        dot = page.locator(f"#p0 circle.vp[data-vp='{shown[-1].believed}']")
        xy = (dot.get_attribute("cx"), dot.get_attribute("cy"))
        assert cur.get_attribute("transform") == f"translate({xy[0]} {xy[1]})"
    # the dialog gives LE at each answer, and the metrics the localization metrics
    les = page.locator("#p0 li.utt.guide .belief").all_inner_texts()
    assert len(les) == len(rec.beliefs) and all(f"LE {b.error:.2f} m" in t for t, b in zip(les, rec.beliefs))
    le = page.inner_text("#p0 table.metrics tr[data-metric='LE (m)'] td")
    assert float(le) == pytest.approx(rec.metrics["le"], abs=2e-3)
    assert page.inner_text("#p0 table.metrics tr[data-metric='DTC'] td") == str(int(rec.metrics["dtc"]))
    # a sighted episode has none of it
    spath, rows = site
    page = open_page(browser, page_url(spath, "episode.html", f"e={_with_questions(rows)}"), errors)
    assert page.locator("g.belief-marker, path.belief-line, li.utt .belief").count() == 0
    assert not page.is_visible("#legend-belief")
