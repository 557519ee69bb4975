"""The paper's own numbers (Tables 2 and 3 and the text of section 5), mapped to our
scenario files and planner names, with the paper's inconsistencies noted.

Units: cm and s. "Actual path length" in the paper is the Euclidean (straight) distance
from the start to the target, our ``straight_distance``; "path length travelled" is our
``path_length``. Each scenario's row was obtained from the paper's single figure run
(the text says 50 runs per environment, but reports one value, no spread).
"""
from __future__ import annotations

PAPER = ("Online path planning of mobile robot using grasshopper algorithm in a dynamic and "
         "unknown environment")

TABLE2: dict[str, dict] = {
    "static30": {
        "row": "Static obstacles", "obstacles": 30, "straight_distance": 121.79,
        "path_length": 149.79, "arrival_time": 40.15, "text_path_length": 140.79,
        "text_arrival_time": 40.15,
        "notes": "path length: Table 2 gives 149.79 cm, the Fig. 5 text 140.79 cm; arrival "
                 "time: Table 2 and the Fig. 5 text give 40.15 s, the discussion of Table 2 "
                 "says 42.5 s (and repeats 149.79 cm)",
    },
    "dynamic45": {
        "row": "Dynamic obstacles", "obstacles": 45, "straight_distance": 122.82,
        "path_length": 135.33, "arrival_time": 38.0, "text_path_length": 135.33,
        "text_arrival_time": 38.0,
        "notes": "the text says 'nearly' 38 s",
    },
    "dynamic-target": {
        "row": "Dynamic target", "obstacles": 0, "straight_distance": 95.13,
        "path_length": 80.93, "arrival_time": 20.1, "text_path_length": 80.93,
        "text_arrival_time": 20.1,
        "notes": "moving target: the travelled 80.93 cm is shorter than the 95.13 cm "
                 "'actual' distance (to the target's initial position), so no shortest "
                 "path is defined; the target's motion is not given in the paper",
    },
    "dynamic-target-static30": {
        "row": "Dynamic target with static obstacle", "obstacles": 30,
        "straight_distance": 121.99, "path_length": 126.53, "arrival_time": 33.8,
        "text_path_length": 126.53, "text_arrival_time": 40.8,
        "notes": "arrival time: Table 2 gives 33.8 s, the Fig. 8 text 40.8 s; moving target",
    },
    "mixed20-15": {
        "row": "Combination of static and dynamic obstacle", "obstacles": 35,
        "straight_distance": 125.74, "path_length": 140.3, "arrival_time": 37.0,
        "text_path_length": 140.30, "text_arrival_time": 37.0,
        "notes": "20 static + 15 dynamic obstacles",
    },
}
"""Table 2 (GOA), keyed by our scenario name (deploy/scenarios/NAME.yaml)."""

TABLE3_SCENARIO = "comparison"
"""Our scenario for Table 3's environment (Fig. 10: 10 static + 5 moving obstacles,
straight distance 122.96 cm)."""
TABLE3_STRAIGHT = 122.96

TABLE3: dict[str, dict] = {
    "goa": {"method": "Grasshopper algorithm", "path_length": 144.34, "time": 32.02},
    "pso": {"method": "PSO", "path_length": 161.0, "time": 68.2},
    "ga": {"method": "GA", "path_length": 144.5, "time": 94.31},
    "dstar-lite": {"method": "D*", "path_length": 198.08, "time": 132.8},
    "neuro-fuzzy": {"method": "Nero-Fuzzy", "path_length": 145.60, "time": 122.6},
    "rrt-star": {"method": "RRT*", "path_length": 145.96, "time": 105.5},
}
"""Table 3, keyed by our planner name (the paper's D* is our dstar-lite, its 'Nero-Fuzzy'
our neuro-fuzzy)."""

TABLE3_NOTES = (
    "Table 3's column is headed 'Arrival time (Sec)' but its caption and the text speak of "
    "'computational time'; GOA's 32.02 s matches neither its Table 2 arrival times "
    "(37-40 s in other environments) nor a per-step computation time, so we compare it "
    "with our arrival time (sim s) and report our planning time (ms per step) separately. "
    "The paper gives one value per method, no spread, and no parameters of the baselines."
)

REPRODUCE_TOLERANCE = 0.10
"""A paper number counts as reproduced when our mean is within this relative distance of
it (and every run succeeded where the paper reports zero failures)."""


def table2_row(scenario: str) -> dict | None:
    return TABLE2.get(scenario)


def table3_row(planner: str) -> dict | None:
    return TABLE3.get(planner)


def compare(ours: float | None, paper: float | None,
            tolerance: float = REPRODUCE_TOLERANCE) -> str:
    """'reproduced' / 'not reproduced (+12 %)' / 'no data' for one number."""
    if paper is None:
        return "not in the paper"
    if ours is None:
        return "not reproduced (no successful run)"
    rel = (ours - paper) / paper
    if abs(rel) <= tolerance:
        return f"reproduced ({rel:+.0%})"
    return f"not reproduced ({rel:+.0%})"
