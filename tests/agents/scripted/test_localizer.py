"""Localizers of a blind guide (issue #29): the filter, random and oracle localizers, the composed
BlindGuide, and the whereabouts the template questioner describes."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from agents.scripted.guide import TemplateGuide
from agents.scripted.language import describe_whereabouts, parse_tags, parse_whereabouts
from agents.scripted.localizer import (
    BlindGuide,
    FilterLocalizer,
    House,
    LocalizerError,
    OracleLocalizer,
    RandomLocalizer,
)
from agents.scripted.questioner import TemplateQuestioner
from gameplay.aec import raw_env
from gameplay.observe import house_text
from gameplay.state import TURN_STEP
from scenarios.sets import load_game_set


@pytest.fixture(scope="module")
def small():
    """A small procedural house (its first game) and a blind env on it."""
    games = load_game_set("procedural:1:3")
    e = raw_env(games=games, mode="regular", guide_blind=True)
    e.reset(seed=0, options={"game": 0})
    return e


def _description(st, v: int, h: int, moves: int, max_len: int = 4096) -> tuple[str, tuple]:
    """What the template questioner says at viewpoint ``v`` facing heading ``h * 30`` degrees, and the
    facts it says (room, direction-object pairs)."""
    st.pos, st.heading = v, h * TURN_STEP
    seen = parse_tags(st.tags_by_direction())
    room = st.scene.room_name(st.graph.ids[v])
    text = describe_whereabouts(room, seen, moves, "Where is it?", first=True, max_len=max_len)
    return text, (room, frozenset((w, t) for w, ts in seen.items() for t in ts))


# ----------------------------------------------------------------------------- the language
def test_whereabouts_round_trip():
    seen = {"ahead": ["sofa", "tv"], "left": ["fridge"], "behind": ["bed"]}
    text = describe_whereabouts("living room", seen, 4, "Where is the lamp?")
    assert text == (
        "I'm in the living room. Ahead of me: sofa, tv. To my left: fridge. Behind me: bed. "
        "I've moved 4 steps since your last answer. Where is the lamp?"
    )
    said = parse_whereabouts(text)
    assert (said.room, said.seen, said.moves) == ("living room", seen, 4)
    first = parse_whereabouts(describe_whereabouts("room 7", {}, 0, "Where?", first=True))
    assert (first.room, first.seen, first.moves) == ("room 7", {}, 0)
    assert parse_whereabouts("Turn left, then go straight.") == parse_whereabouts("")


def test_whereabouts_read_as_an_uncased_model_says_them():
    text = describe_whereabouts("living room", {"ahead": ["sofa"], "slightly left": ["tv"]}, 2, "Where?")
    decoded = "i ' m in the living room . ahead of me : sofa . slightly to my left : tv . i ' ve moved 2 steps since your last answer . where ?"
    assert parse_whereabouts(decoded) == parse_whereabouts(text) == parse_whereabouts(text.upper())


def test_whereabouts_fit_the_utterance_limit():
    seen = {w: [f"object{k}" for k in range(30)] for w in ("ahead", "left", "right", "behind")}
    text = describe_whereabouts("kitchen", seen, 12, "Where is the lamp?", max_len=200)
    assert len(text) <= 200 and text.endswith("Where is the lamp?") and "12 steps" in text
    said = parse_whereabouts(text)
    assert said.room == "kitchen" and all(said.seen[w] for w in ("ahead", "left", "right", "behind"))


# ----------------------------------------------------------------------------- the filter
def test_filter_localizes_exactly_when_the_description_singles_out_one_viewpoint(small):
    """With a prior over the whole house (as many moves as viewpoints), the filter's belief is the
    true viewpoint whenever no other viewpoint, facing any way, would be described the same, and
    otherwise one of the viewpoints that would."""
    st = small.game
    n = len(st.graph)
    facts = {}
    texts = []
    for v in range(n):
        for h in range(12):
            text, key = _description(st, v, h, moves=n)
            facts.setdefault(key, set()).add(v)
            texts.append((v, text, key))
    obs = {"house": house_text(st.scene), "start": st.game.start, "phase": "locate"}
    loc = FilterLocalizer()
    unique = 0
    for v, text, key in texts:
        loc.reset([0])
        (belief,) = loc.act([{**obs, "question": text}])
        got = st.graph.index[belief]
        assert got in facts[key], (v, text)
        if facts[key] == {v}:
            unique += 1
            assert got == v, (v, text)
    assert unique > n  # most (viewpoint, heading) descriptions single one out in this house


def test_filter_prior_follows_the_moves(small):
    """Without any description, the belief stays on the start for 0 moves and spreads within n hops."""
    st = small.game
    house = House.of({"house": house_text(st.scene)})
    start = st.graph.index[st.game.start]
    loc = FilterLocalizer(follow=0.0)
    obs = {"house": house_text(st.scene), "start": st.game.start}
    loc.reset([0])
    assert loc.act([{**obs, "question": "I haven't moved yet. Where?"}]) == [st.game.start]
    track = loc.slot_state(0)
    np.testing.assert_allclose(track.belief[start], 1.0)
    loc.act([{**obs, "question": "I've moved 2 steps since your last answer. Where?"}])
    support = np.flatnonzero(track.belief > 0)
    assert set(support) == set(np.flatnonzero(house.hops[start] <= 2))
    np.testing.assert_allclose(track.belief.sum(), 1.0)


def test_filter_follows_the_path_it_gave(small):
    """After an answer, ``follow`` of the belief goes where that answer's path leads."""
    st = small.game
    obs = {"house": house_text(st.scene), "start": st.game.start}
    loc = FilterLocalizer(follow=1.0)
    loc.reset([0])
    loc.act([{**obs, "question": "I haven't moved yet."}])
    path = json.loads(st.guide_path_text())
    loc.observe_answers([{**obs, "belief": st.game.start, "path": json.dumps(path)}], ["..."], [0])
    k = min(2, len(path["steps"]))
    (belief,) = loc.act([{**obs, "question": f"I've moved {k} steps since your last answer."}])
    assert belief == (path["steps"][k - 1]["viewpoint"] if k else st.game.start)


def test_filter_options_are_checked():
    with pytest.raises(ValueError, match="follow"):
        FilterLocalizer(follow=2)
    with pytest.raises(ValueError, match="eps"):
        FilterLocalizer(eps="0")
    with pytest.raises(LocalizerError, match="guide_blind"):
        FilterLocalizer().act([{"question": "hi"}])


# ----------------------------------------------------------------------------- random and oracle
def test_random_localizer_is_uniform_and_seeded_per_episode(small):
    st = small.game
    obs = {"house": house_text(st.scene)}
    loc = RandomLocalizer()
    draws = {}
    for seed in (1, 2):
        loc.reset([seed])
        draws[seed] = [loc.act([obs])[0] for _ in range(50)]
    loc.reset([1])
    assert [loc.act([obs])[0] for _ in range(50)] == draws[1] != draws[2]
    assert set(draws[1]) <= set(st.graph.ids) and len(set(draws[1] + draws[2])) > 10


def test_oracle_localizer_reads_the_privileged_viewpoint():
    assert OracleLocalizer().act([{}], [{"viewpoint": "abc"}]) == ["abc"]
    with pytest.raises(LocalizerError, match="infos"):
        OracleLocalizer().act([{}], [{}])


# ----------------------------------------------------------------------------- composition
class _Echo:
    """A policy that says which policy it is, and remembers what it was shown."""

    def __init__(self, word: str):
        self.word, self.seen, self.answers = word, [], []

    def reset(self, seeds, slots=None):
        self.seen.append(("reset", list(seeds)))

    def act(self, observations, infos=None, slots=None):
        return [f"{self.word}:{s}" for s in slots]

    def observe_answers(self, observations, answers, slots):
        self.answers.append((list(answers), list(slots)))


def test_blind_guide_dispatches_on_the_phase():
    loc, ans = _Echo("loc"), _Echo("ans")
    g = BlindGuide(loc, ans)
    g.reset([3])
    assert loc.seen == ans.seen == [("reset", [3])]
    obs = [{"phase": "locate"}, {"phase": "answer"}, {}, {"phase": "locate"}]
    assert g.act(obs, None, [5, 6, 7, 8]) == ["loc:5", "ans:6", "ans:7", "loc:8"]
    assert loc.answers == [(["ans:6", "ans:7"], [6, 7])]
    assert not g.gathers_batch


def test_template_questioner_describes_only_for_a_blind_guide():
    rng = lambda: np.random.default_rng(0)  # noqa: E731
    sighted = {"target": "lamp", "tags": "ahead: sofa; left: tv", "dialog": ""}
    q = TemplateQuestioner()
    assert q.question(sighted, rng()) == TemplateQuestioner(describe=False).question(sighted, rng())
    blind = {**sighted, "room": "kitchen", "moves": 0}
    text = q.question(blind, rng())
    said = parse_whereabouts(text)
    assert (said.room, said.seen, said.moves) == ("kitchen", {"ahead": ["sofa"], "left": ["tv"]}, 0)
    assert "yet" in text  # no answer so far
    assert "since your last answer" in q.question({**blind, "moves": 3, "dialog": "Q: a\nA: b\n"}, rng())
    assert TemplateQuestioner(describe=False).question(blind, rng()) == q.question(sighted, rng())


def test_blind_template_guide_answers_from_the_belief(small):
    """The answering guide of a BlindGuide sees the look-ahead from the believed viewpoint."""
    e = raw_env(games=small.games, mode="regular", guide_blind=True)
    e.reset(seed=1, options={"game": 0})
    e.step("Where am I?")  # the opening question
    obs = e.observe("guide")
    assert obs["phase"] == "locate" and obs["belief"] == "" and json.loads(obs["path"])["steps"] == []
    far = int(np.argmax(e.game.graph.dist[e.game.pos]))
    e.step(e.game.graph.ids[far])
    obs = e.observe("guide")
    assert obs["phase"] == "answer" and obs["belief"] == e.game.graph.ids[far]
    assert obs["path"] == e._observer.lookahead(e.game, far)[1]
    answer = TemplateGuide().act([obs], None, [0])[0]
    e.step(answer)
    rec_le = e.game.beliefs[-1].error
    assert math.isclose(rec_le, float(e.game.graph.dist[far, e.game.pos]))
