"""The shared learning-rate schedule of the training configs."""

from __future__ import annotations

import pytest

from agents.config import lr_at
from scenarios.errors import ScenarioError


def test_lr_at_warms_up_then_holds_or_decays_to_a_tenth():
    assert lr_at(0, 100, 4, 1.0) == pytest.approx(0.25) and lr_at(3, 100, 4, 1.0) == pytest.approx(1.0)
    assert lr_at(4, 100, 4, 1.0, "cosine") == pytest.approx(1.0)
    assert lr_at(100, 100, 4, 1.0, "cosine") == pytest.approx(0.1)
    assert lr_at(52, 100, 4, 1.0, "cosine") == pytest.approx(0.55)
    assert lr_at(80, 100, 0, 2.0, "constant") == 2.0
    with pytest.raises(ScenarioError, match="lr_schedule"):
        lr_at(0, 10, 0, 1.0, "linear")
