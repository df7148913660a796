"""HumanPolicy driven by scripted input."""

from __future__ import annotations

import re

import pytest

from agents.scripted.guide import TemplateGuide
from agents.scripted.human import HumanInputEnded, HumanPolicy, role_of
from agents.scripted.navigators import FollowerNavigator, OracleNavigator
from agents.scripted.questioner import TemplateQuestioner
from gameplay.env import env as make_env
from gameplay.env import raw_env
from gameplay.play import play_episode
from scenarios.sets import load_game_set

_STEP_LINE = re.compile(r"^\s+\d+\. ([a-z ]+) \(", re.MULTILINE)


@pytest.fixture(scope="module")
def games():
    return load_game_set("procedural:6")


class ScriptedGuide:
    """Plays the guide from what HumanPolicy shows: reads the listed steps, answers with their turns.
    The first answer of each question is invalid once (empty, too long, then non-ASCII) to test re-prompts."""

    def __init__(self):
        self.shown: list[str] = []
        self.prompts: list[str] = []
        self.bad = ["", "x" * 600, "caf\u00e9"]
        self.answers: list[str] = []

    def output(self, text: str) -> None:
        self.shown.append(text)

    def input(self, prompt: str) -> str:
        self.prompts.append(prompt)
        if self.bad:
            return self.bad.pop(0)
        screen = next(s for s in reversed(self.shown) if "The navigator asks" in s)
        turns = _STEP_LINE.findall(screen)
        if "the goal room." in screen:
            text = "You're in the goal room, stop here."
        else:
            text = ", then ".join(f"go {t}" for t in turns) + (
                ". Then stop." if "GOAL ROOM" in screen else "."
            )
        self.answers.append(text)
        return text


def test_human_guide_plays_a_whole_episode(games):
    script = ScriptedGuide()
    guide = HumanPolicy(input_fn=script.input, output_fn=script.output)
    lineup = {"navigator": FollowerNavigator(), "questioner": TemplateQuestioner(), "guide": guide}
    e = make_env(games=games, mode="regular")
    rec = play_episode(e, lineup, seed=1, game=1)
    said = [u.text for u in rec.transcript if u.speaker == "guide"]
    assert said == script.answers and len(said) == len(rec.ask_steps) >= 1
    assert rec.terminated or rec.truncated
    assert rec.metrics["gp"] > 0  # the scripted person's directions help
    assert any("Please type something" in s for s in script.shown)
    assert any("at most 512" in s for s in script.shown)
    assert any("plain ASCII" in s for s in script.shown)
    assert all(p == "Your answer: " for p in script.prompts)
    assert "The next steps of the shortest path:" in script.shown[0]


def test_human_navigator_validates_moves(games):
    e = raw_env(games=games, mode="regular")
    e.reset(seed=0, options={"game": 0})
    e.step("where?")
    e.step("go straight")
    obs = e.observe("navigator")  # ASK is masked right after an exchange
    lines = iter(["a", "99", "hello", "", "1"])
    shown: list[str] = []
    human = HumanPolicy(input_fn=lambda p: next(lines), output_fn=shown.append)
    assert human.act([obs])[0] == 2
    assert "Places you can go:" in shown[0] and "Q: where?" in shown[0] and "In view:" in shown[0]
    assert "a = ask" not in shown[0] and "s = stop here" in shown[0]
    assert sum("not a legal move" in s for s in shown) == 4
    assert HumanPolicy(input_fn=lambda p: "S").act([obs])[0] == 0


def test_human_navigator_turn_based_and_general(games):
    e = raw_env(games=games, action_space="turn")
    e.reset(seed=0, options={"game": 0})
    obs = e.observe("navigator")
    for line, action in (("l", 0), ("right", 1), ("a", 6), ("s", 5)):
        assert HumanPolicy(input_fn=lambda p, x=line: x, output_fn=lambda s: None).act([obs])[0] == action
    shown: list[str] = []
    HumanPolicy(input_fn=lambda p: "l", output_fn=shown.append).act([obs])
    assert "a = ask a question" in shown[0] and "l = turn left" in shown[0]


def test_human_questioner_and_roles(games):
    e = raw_env(games=games)
    e.reset(seed=0, options={"game": 0})
    nav = e.observe("navigator")
    e.step(1)  # ASK
    q = e.observe("questioner")
    shown: list[str] = []
    assert (
        HumanPolicy(input_fn=lambda p: "  Where is it?  ", output_fn=shown.append).act([q])[0]
        == "Where is it?"
    )
    assert "goal room contains a" in shown[0]
    e.step("Where is it?")
    assert [role_of(o) for o in (nav, q, e.observe("guide"))] == ["navigator", "questioner", "guide"]


def test_human_eof_is_a_clear_error(games):
    e = raw_env(games=games, mode="regular")

    def eof(prompt):
        raise EOFError

    lineup = {
        "navigator": OracleNavigator(),
        "questioner": HumanPolicy(input_fn=eof, output_fn=lambda s: None),
        "guide": TemplateGuide(),
    }
    with pytest.raises(HumanInputEnded, match="questioner"):
        play_episode(e, lineup, seed=0, game=0)
    assert issubclass(HumanInputEnded, EOFError)
