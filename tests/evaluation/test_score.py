"""The clutter score: success x OT / clip(AT, 4 OT, 8 OT), OT = shortest / 2 m/s."""
from __future__ import annotations

import pytest

from services.evaluation.metrics import score


def test_score_formula_in_metres():
    # shortest 10 m: OT = 5 s; the clip range is 20-40 s
    assert score("success", 30.0, 10.0, "m") == pytest.approx(5 / 30)
    assert score("success", 12.0, 10.0, "m") == pytest.approx(0.25)        # faster: capped
    assert score("success", 80.0, 10.0, "m") == pytest.approx(0.125)       # slower: floored
    assert score("collision", None, 10.0, "m") == 0.0
    assert score("timeout", None, 10.0, "m") == 0.0


def test_score_converts_the_reference_speed_into_the_scene_unit():
    # 1000 cm at 200 cm/s: OT = 5 s, as for 10 m
    assert score("success", 30.0, 1000.0, "cm") == pytest.approx(score("success", 30.0, 10.0, "m"))
    assert score("success", 30.0, 10.0, "cm") == pytest.approx(0.125)      # a tiny course: floor


def test_no_score_without_a_shortest_path():
    assert score("success", 30.0, None, "m") is None
    assert score("success", 30.0, 0.0, "m") is None
