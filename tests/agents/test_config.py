"""The shared config helpers of the training commands: the learning-rate schedule, resume checks."""

from __future__ import annotations

import dataclasses

import pytest

from agents.config import changed_fields, config_to_dict, lr_at
from scenarios.errors import ScenarioError


def test_lr_at_warms_up_then_holds_or_decays_to_a_tenth():
    assert lr_at(0, 100, 4, 1.0) == pytest.approx(0.25) and lr_at(3, 100, 4, 1.0) == pytest.approx(1.0)
    assert lr_at(4, 100, 4, 1.0, "cosine") == pytest.approx(1.0)
    assert lr_at(100, 100, 4, 1.0, "cosine") == pytest.approx(0.1)
    assert lr_at(52, 100, 4, 1.0, "cosine") == pytest.approx(0.55)
    assert lr_at(80, 100, 0, 2.0, "constant") == 2.0
    with pytest.raises(ScenarioError, match="lr_schedule"):
        lr_at(0, 10, 0, 1.0, "linear")


def test_changed_fields_lets_older_runs_resume_and_names_what_differs():
    @dataclasses.dataclass
    class Cfg:
        lr: float = 0.1
        iters: int = 10
        tags: list = dataclasses.field(default_factory=list)

    saved = config_to_dict(Cfg())
    assert changed_fields(saved, Cfg()) == []
    assert changed_fields(saved, Cfg(lr=0.2, iters=20)) == ["iters", "lr"]
    assert changed_fields(saved, Cfg(iters=20), ignore={"iters"}) == []
    older = {"lr": 0.1}  # saved before iters and tags existed: they count as their defaults
    assert changed_fields(older, Cfg()) == [] and changed_fields(older, Cfg(iters=5)) == ["iters"]
    assert changed_fields({**saved, "gone": 1}, Cfg()) == ["gone"]  # a field since removed
