"""Table 4: tracked and true perception side by side, failures put down to tracker or planner."""
from __future__ import annotations

import json

from services.evaluation.table4 import failure_split, main, paired_arrival, table4_markdown


def _row(planner, seed, outcome, perception, score=None, scen="crowd"):
    r = {"scenario": scen, "planner": planner, "seed": seed, "outcome": outcome,
         "path_length": 12.0 if outcome == "success" else None, "ratio_shortest": 1.2,
         "arrival_time": 8.0, "perception": perception, "sets": []}
    if score is not None:
        r["score"] = score
    return r


TRACKED = [_row("goa", 1, "success", "tracked"), _row("goa", 2, "collision", "tracked"),
           _row("goa", 3, "timeout", "tracked"), _row("goa", 4, "success", "tracked"),
           _row("pso", 1, "collision", "tracked")]
TRUTH = [_row("goa", 1, "success", "truth"), _row("goa", 2, "success", "truth"),
         _row("goa", 3, "timeout", "truth"), _row("goa", 4, "collision", "truth")]


def test_failures_are_split_by_pairing_seeds():
    split = failure_split(TRACKED, TRUTH)
    assert split[("crowd", "goa")] == {"paired": 4, "tracker": 1, "planner": 1, "truth_only": 1}
    assert ("crowd", "pso") not in split           # no truth run to pair with


def test_table_has_both_perceptions_and_score_only_when_lines_have_it():
    md = table4_markdown(TRACKED, TRUTH)
    goa = next(ln for ln in md.splitlines() if ln.startswith("| goa |"))
    assert goa.startswith("| goa | 50 % | 50 % | 25 % | 25 % | 25 % | 25 % | 1.200 | 1.200 | 8.00 | 8.00 |")
    assert goa.endswith("| 1 / 1 / 1 (of 4) |")
    assert "score" not in md.split("## crowd")[1]
    pso = next(ln for ln in md.splitlines() if ln.startswith("| pso |"))
    assert "not run" in pso
    passive = [dict(r, collision_kind="at_rest") if r["outcome"] == "collision" else r
               for r in TRACKED]
    goa = next(ln for ln in table4_markdown(passive, TRUTH).splitlines() if ln.startswith("| goa |"))
    assert goa.startswith("| goa | 50 % | 50 % | 25 % (1 passive) | 25 % | 25 % |")
    md2 = table4_markdown([dict(r, score=0.5) for r in TRACKED], [dict(r, score=1.0) for r in TRUTH])
    assert "score tracked | score truth" in md2
    assert "| 0.500 | 1.000 |" in next(ln for ln in md2.splitlines() if ln.startswith("| goa |"))


def _write(d, rows):
    d.mkdir()
    (d / "episodes.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))


def test_cli_writes_page_and_figures_and_refuses_swapped_dirs(tmp_path, capsys):
    _write(tmp_path / "tracked", TRACKED)
    _write(tmp_path / "truth", TRUTH)
    out = tmp_path / "docs" / "table4.md"
    assert main(["--tracked", str(tmp_path / "tracked"), "--truth", str(tmp_path / "truth"),
                 "--out", str(out), "--figures", str(tmp_path / "docs" / "img")]) == 0
    assert (tmp_path / "docs" / "img" / "table4-crowd.png").stat().st_size > 1000
    assert "![table4-crowd](img/table4-crowd.png)" in out.read_text()
    assert main(["--tracked", str(tmp_path / "truth"), "--truth", str(tmp_path / "tracked"),
                 "--out", str(out)]) == 2
    assert "perception" in capsys.readouterr().err


def test_arrival_is_compared_on_the_seeds_both_finished():
    rows = [dict(_row("goa", k, "success", "tracked"), arrival_time=10.0 + k) for k in (1, 2, 3)]
    rows += [dict(_row("dwa", 1, "success", "tracked"), arrival_time=9.0),
             _row("dwa", 2, "collision", "tracked"), _row("dwa", 3, "collision", "tracked"),
             _row("pso", 1, "collision", "tracked")]
    lead, pairs = paired_arrival(rows, "crowd")
    assert lead == "goa"                       # three successes against one
    assert pairs == [("dwa", 1, 9.0, 11.0)]    # dwa's one seed against goa's same seed (not 12.0)
    md = table4_markdown(rows, [])
    assert "| dwa | 1 | 9.00 | 11.00 | 0.818 |" in md
    assert paired_arrival(rows, "clutter") is None
