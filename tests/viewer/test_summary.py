"""The episode line for people: rounded, with units, the same figures in cm and m; the
full detail as JSON with a glossary."""
from __future__ import annotations

import doctest
import json

from services.viewer import summary
from services.viewer.summary import human_line, write_detail

RES = {"outcome": "collision", "time": 12.34, "path_length": 57.123, "arrival_time": None,
       "straight_distance": 121.79, "min_clearance": -0.02, "unsafe_time": 1.2,
       "safety_distance": 1.5, "unit": "cm", "steps": 123}


def test_the_docstring_example_holds():
    assert doctest.testmod(summary).failed == 0


def test_a_collision_line_says_when_and_how_close_with_units():
    line = human_line(RES, scenario="dynamic45", seed=7)
    assert line == ("dynamic45 seed 7: collision at 12.3 s, path 57.12 cm (0.47 x straight "
                    "121.8 cm), closest -0.02 cm, unsafe 1.2 s (< 1.5 cm)")


def test_the_same_episode_in_metres_reads_the_same_figures():
    m = {**RES, "unit": "m", **{k: RES[k] * 0.01 for k in ("path_length", "straight_distance",
                                                             "min_clearance", "safety_distance")}}
    a = human_line(RES).replace(" cm", " U")
    b = human_line(m).replace(" m", " U")
    strip = lambda s: [w for w in s.split() if not w[0].isdigit() and not w[0] == "-"]
    assert strip(a) == strip(b)
    assert "0.5712 m" in human_line(m) and "-0.0002 m" in human_line(m)


def test_the_detail_file_holds_everything_and_explains_it(tmp_path):
    path = write_detail(tmp_path / "run.json", RES, scenario="dynamic45", seed=7)
    doc = json.loads(path.read_text())
    assert doc["scenario"] == "dynamic45" and doc["steps"] == 123 and doc["time"] == 12.34
    assert "unsafe_time" in doc["glossary"] and "safety_distance" in doc["glossary"]
