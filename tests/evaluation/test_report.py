"""report.md and docs/results.md: the paper's numbers beside ours, the verdicts, the
paper's inconsistencies, the machine and date."""
from __future__ import annotations

import os

from services.evaluation import paper
from services.evaluation.report import main as report_main
from services.evaluation.report import report_markdown, results_markdown, write_rows


def _row(scen, planner, seed, outcome="success", L=150.0, t=40.0, shortest=125.0):
    return dict(outcome=outcome, path_length=L, arrival_time=t if outcome == "success" else None,
                straight_distance=121.79, min_clearance=0.5, steps=400, plan_ms_p50=5.0,
                plan_ms_p99=9.0, scenario=scen, planner=planner, seed=seed,
                shortest_path=shortest, ratio_shortest=None if shortest is None else L / shortest,
                ratio_straight=L / 121.79, unsafe_time=1.0, smoothness=0.05)


def test_paper_tables_and_their_inconsistencies():
    assert paper.TABLE2["static30"]["path_length"] == 149.79
    assert paper.TABLE2["static30"]["text_path_length"] == 140.79
    assert paper.TABLE2["dynamic-target-static30"]["arrival_time"] == 33.8
    assert paper.TABLE2["dynamic-target-static30"]["text_arrival_time"] == 40.8
    assert "42.5" in paper.TABLE2["static30"]["notes"]
    assert paper.TABLE3["dstar-lite"]["method"] == "D*"
    assert set(paper.TABLE3) == {"goa", "pso", "ga", "dstar-lite", "neuro-fuzzy", "rrt-star"}
    assert paper.compare(150.0, 149.79).startswith("reproduced")
    assert paper.compare(200.0, 149.79) == "not reproduced (+34%)"
    assert paper.compare(None, 149.79).startswith("not reproduced")


def test_report_puts_the_paper_beside_ours():
    rows = [_row("static30", "goa", 1, L=150.0, t=40.0), _row("static30", "goa", 2, L=152.0, t=41.0),
            _row("comparison", "goa", 1, L=210.0, t=43.0), _row("comparison", "apf", 1, "collision"),
            _row("dynamic-target", "goa", 1, L=90.0, t=20.0, shortest=None)]
    md = report_markdown(rows, figures={"static30": ["figures/trajectory-static30-goa.png"]})
    s30 = md.split("## static30")[1].split("## comparison")[0]
    assert "149.79" in s30 and "40.15" in s30
    assert "151.00 ± 1.00" in s30                                   # ours: mean ± std
    assert "path length reproduced" in s30 and "arrival time reproduced" in s30
    assert "140.79" in s30 and "42.5" in s30                        # inconsistencies stated
    assert "![trajectory-static30-goa](figures/trajectory-static30-goa.png)" in s30
    cmp_ = md.split("## comparison")[1].split("## dynamic-target")[0]
    assert "144.34" in cmp_ and "not reproduced (+45%)" in cmp_     # 210 vs 144.34
    assert "| D* | dstar-lite: not run |" in cmp_
    assert "(not in the paper) | apf" in cmp_
    dt = md.split("## dynamic-target")[1]
    assert "None (moving target)" in dt and "80.93" in dt


def test_results_markdown_and_its_cli(tmp_path):
    t2 = [_row(s, "goa", 1) for s in ("static30", "dynamic45")]
    t3 = [_row("comparison", p, 1) for p in ("goa", "pso")]
    md = results_markdown(t2, t3)
    assert f"{os.cpu_count()} cores" in md and "UTC" in md
    assert "| dynamic-target | Dynamic target | 0 | – |" in md      # not run: said so
    assert "not run" in md and "| PSO | pso |" in md
    d2, d3 = tmp_path / "t2", tmp_path / "t3"
    d2.mkdir(), d3.mkdir()
    write_rows(t2, d2 / "episodes.jsonl"), write_rows(t3, d3 / "episodes.jsonl")
    out = tmp_path / "results.md"
    assert report_main(["--table2", str(d2), "--table3", str(d3), "--out", str(out)]) == 0
    assert "Table 2" in out.read_text() and "Table 3" in out.read_text()
    assert report_main(["--table2", str(tmp_path / "none"), "--table3", str(d3),
                        "--out", str(out)]) == 2


def test_results_figures_are_copied_and_linked_relative_to_the_file(tmp_path):
    d2, d3 = tmp_path / "t2", tmp_path / "t3"
    for d, names in ((d2, ["trajectory-static30-goa.png", "comparison-static30.png"]),
                     (d3, ["trajectory-comparison-apf.png", "comparison-comparison.png"])):
        (d / "figures").mkdir(parents=True)
        for n in names:
            (d / "figures" / n).write_bytes(b"\x89PNG" + n.encode())
    write_rows([_row("static30", "goa", 1)], d2 / "episodes.jsonl")
    write_rows([_row("comparison", "apf", 1)], d3 / "episodes.jsonl")
    out = tmp_path / "docs" / "results.md"
    img = tmp_path / "docs" / "img" / "results"
    assert report_main(["--table2", str(d2), "--table3", str(d3), "--out", str(out),
                        "--figures", str(img)]) == 0
    md = out.read_text()
    # GOA's Table 2 trajectory and every Table 3 figure; not Table 2's comparison figure
    assert sorted(p.name for p in img.iterdir()) == [
        "comparison-comparison.png", "trajectory-comparison-apf.png", "trajectory-static30-goa.png"]
    assert (img / "trajectory-comparison-apf.png").read_bytes().endswith(b"apf.png")
    assert "](img/results/comparison-comparison.png)" in md
    assert md.index("trajectory-static30-goa") < md.index("comparison-comparison.png)")
