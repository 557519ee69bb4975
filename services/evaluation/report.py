"""report.md (one bench run, ours beside the paper's numbers) and docs/results.md (the
paper's Tables 2 and 3 regenerated from bench output directories).

    python -m services.evaluation.report --table2 out/results/table2 \
        --table3 out/results/table3 --out docs/results.md
    # + the differential-drive runs (goanav bench --drive unicycle) beside the holonomic:
    ...  --drive unicycle=out/results/unicycle     (DIR/table2, DIR/table3)
"""
from __future__ import annotations

import argparse
import csv
import datetime as _dt
import json
import os
import platform
import shutil
import sys
from pathlib import Path
from typing import Any, Iterable

from . import paper
from .metrics import SUMMARY_COLUMNS, summarise


# --------------------------------------------------------------------------- files
def read_rows(path: str | Path) -> list[dict]:
    """The lines of an episodes.jsonl (a bench output directory or the file)."""
    p = Path(path)
    if p.is_dir():
        p = p / "episodes.jsonl"
    return [json.loads(ln) for ln in p.read_text().splitlines() if ln.strip()]


def write_rows(rows: Iterable[dict], path: str | Path) -> Path:
    p = Path(path)
    with p.open("w") as f:
        for r in rows:
            f.write(json.dumps(r) + "\n")
    return p


def write_summary_csv(summary: list[dict], path: str | Path) -> Path:
    p = Path(path)
    with p.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(SUMMARY_COLUMNS))
        w.writeheader()
        for s in summary:
            w.writerow({k: ("" if s.get(k) is None else s[k]) for k in SUMMARY_COLUMNS})
    return p


# --------------------------------------------------------------------------- formatting
def _f(x: Any, nd: int = 2) -> str:
    return "–" if x is None else f"{x:.{nd}f}"


def _pm(mean: Any, std: Any, nd: int = 2) -> str:
    return "–" if mean is None else f"{mean:.{nd}f} ± {_f(std, nd)}"


def _pct(x: Any) -> str:
    return "–" if x is None else f"{100 * x:.0f} %"


def machine() -> str:
    """The machine, as results are stated with it."""
    return (f"{platform.machine()} {platform.processor() or ''}".strip() +
            f", {os.cpu_count()} cores, {platform.system()} {platform.release()}, "
            f"Python {platform.python_version()}")


def _our_table(summ: list[dict]) -> list[str]:
    head = ("| planner | runs | success | coll. | timeout | blocked | path (cm) mean ± std "
            "| median | / shortest | / straight | arrival (s) mean ± std | unsafe (s) "
            "| smoothness (rad/cm) | plan ms p50 / p99 |")
    out = [head, "|" + "---|" * (head.count("|") - 1)]
    for s in summ:
        out.append(f"| {s['planner']} | {s['runs']} | {_pct(s['success_rate'])} | "
                   f"{s['collisions']} | {s['timeouts']} | {s['blocked']} | "
                   f"{_pm(s['path_length_mean'], s['path_length_std'])} | "
                   f"{_f(s['path_length_median'])} | {_f(s['ratio_shortest_mean'], 3)} | "
                   f"{_f(s['ratio_straight_mean'], 3)} | "
                   f"{_pm(s['arrival_time_mean'], s['arrival_time_std'])} | "
                   f"{_f(s['unsafe_time_mean'])} | {_f(s['smoothness_mean'], 4)} | "
                   f"{_f(s['plan_ms_p50'], 1)} / {_f(s['plan_ms_p99'], 1)} |")
    return out


def _success_verdict(s: dict) -> str:
    if s["success_rate"] == 1.0:
        return "reproduced (0 % failures)"
    return f"not reproduced ({100 * (1 - (s['success_rate'] or 0)):.0f} % failures vs 0 %)"


def table2_section(scen: str, summ: list[dict]) -> list[str]:
    """Paper row (Table 2) beside ours for one scenario."""
    p = paper.TABLE2[scen]
    lines = [f"Paper: Table 2, row \"{p['row']}\" ({p['obstacles']} obstacles, GOA, one value "
             "per row, failure rate 0).", "",
             "| | runs | success | straight (cm) | shortest (cm) | path (cm) | arrival (s) |",
             "|---|---|---|---|---|---|---|",
             f"| paper (GOA) | 50 | 100 % | {p['straight_distance']:.2f} | – | "
             f"{p['path_length']:.2f} | {p['arrival_time']:.2f} |"]
    for s in summ:
        lines.append(f"| ours: {s['planner']} | {s['runs']} | {_pct(s['success_rate'])} | "
                     f"{_f(s['straight_distance'])} | "
                     f"{_f(s['shortest_path']) if s['shortest_path'] is not None else 'None (moving target)'} | "
                     f"{_pm(s['path_length_mean'], s['path_length_std'])} | "
                     f"{_pm(s['arrival_time_mean'], s['arrival_time_std'])} |")
    lines.append("")
    for s in summ:
        if s["planner"] != "goa":
            continue
        lines.append(f"- goa: path length {paper.compare(s['path_length_mean'], p['path_length'])}, "
                     f"arrival time {paper.compare(s['arrival_time_mean'], p['arrival_time'])}, "
                     f"straight distance {paper.compare(s['straight_distance'], p['straight_distance'], 0.005)}, "
                     f"success {_success_verdict(s)}.")
    lines.append(f"- Paper inconsistencies: {p['notes']}.")
    return lines


def table3_section(summ: list[dict]) -> list[str]:
    """Table 3 (per method) beside ours."""
    by = {s["planner"]: s for s in summ}
    names = list(paper.TABLE3) + [n for n in by if n not in paper.TABLE3]
    sp = next((s["shortest_path"] for s in summ if s.get("shortest_path") is not None), None)
    st = next((s["straight_distance"] for s in summ if s.get("straight_distance") is not None), None)
    lines = [f"Paper: Table 3 (straight distance {paper.TABLE3_STRAIGHT} cm, ours {_f(st)} cm; "
             f"our shortest path among the static obstacles {_f(sp)} cm; the paper's D* is "
             "our dstar-lite, its 'Nero-Fuzzy' (sic) our neuro-fuzzy).", "",
             "| method | ours | runs | success | paper path (cm) | our path (cm) | path | "
             "paper time (s) | our arrival (s) | time | our plan ms p50 |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for n in names:
        p = paper.TABLE3.get(n)
        s = by.get(n)
        if s is None:
            lines.append(f"| {p['method']} | {n}: not run | – | – | {p['path_length']:.2f} | – | "
                         f"not run | {p['time']:.2f} | – | not run | – |")
            continue
        pl, pt = (p["path_length"], p["time"]) if p else (None, None)
        lines.append(f"| {p['method'] if p else '(not in the paper)'} | {n} | {s['runs']} | "
                     f"{_pct(s['success_rate'])} | {_f(pl)} | "
                     f"{_pm(s['path_length_mean'], s['path_length_std'])} | "
                     f"{paper.compare(s['path_length_mean'], pl)} | {_f(pt)} | "
                     f"{_pm(s['arrival_time_mean'], s['arrival_time_std'])} | "
                     f"{paper.compare(s['arrival_time_mean'], pt)} | {_f(s['plan_ms_p50'], 1)} |")
    lines += ["", f"- {paper.TABLE3_NOTES}"]
    return lines


def report_markdown(rows: list[dict], figures: dict[str, list[str]] | None = None,
                    command: str | None = None, note: str | None = None) -> str:
    """report.md for one bench run: per scenario our table, the paper's numbers beside
    ours where the paper has them, and the figures."""
    summary = summarise(rows)
    runs = max((s["runs"] for s in summary), default=0)
    out = ["# goanav bench report", "",
           f"{len(rows)} episodes, up to {runs} runs per scenario x planner; "
           f"{_dt.datetime.now(_dt.timezone.utc):%Y-%m-%d %H:%M} UTC on {machine()}.", ""]
    if command:
        out += ["```", command, "```", ""]
    out += ["Lengths in cm, times in simulation s, smoothness in rad/cm, planning times in "
            "wall ms (docs/evaluation.md defines every metric). Path, ratio, arrival and "
            "smoothness figures are over the successful runs; 'shortest' is the shortest "
            "collision-free path among the static obstacles with full knowledge.", ""]
    if note:
        out += [note, ""]
    scenarios = list(dict.fromkeys(s["scenario"] for s in summary))
    for scen in scenarios:
        summ = [s for s in summary if s["scenario"] == scen]
        out += [f"## {scen}", ""]
        if scen in paper.TABLE2:
            out += table2_section(scen, summ) + [""]
        if scen == paper.TABLE3_SCENARIO:
            out += table3_section(summ) + [""]
        if scen not in paper.TABLE2 and scen != paper.TABLE3_SCENARIO:
            out += ["Not one of the paper's environments: no paper numbers to compare.", ""]
        out += ["All our figures:", ""] + _our_table(summ) + [""]
        errs = [r for r in rows if r["scenario"] == scen and r.get("outcome") == "error"]
        if errs:
            out += [f"{len(errs)} episode(s) could not run, e.g. {errs[0]['planner']} seed "
                    f"{errs[0]['seed']}: {errs[0].get('error')}", ""]
        for fig in (figures or {}).get(scen, []):
            out += [f"![{Path(fig).stem}]({fig})", ""]
    return "\n".join(out) + "\n"


# --------------------------------------------------------------------------- results.md
def results_markdown(table2_rows: list[dict], table3_rows: list[dict],
                     command: str | None = None) -> str:
    """docs/results.md: the paper's Table 2 (GOA on the five scenarios) and Table 3 (every
    planner on comparison.yaml), ours beside the paper's, with machine and date."""
    s2 = {s["scenario"]: s for s in summarise(table2_rows) if s["planner"] == "goa"}
    s3 = [s for s in summarise(table3_rows) if s["scenario"] == paper.TABLE3_SCENARIO]
    now = _dt.datetime.now(_dt.timezone.utc)
    out = ["# Results: the paper's Tables 2 and 3 reproduced", "",
           f"Generated {now:%Y-%m-%d %H:%M} UTC on {machine()} by `make results` "
           "(services/evaluation/report.py from `goanav bench` output). Lengths in cm, "
           "times in simulation s, planning time in wall ms per control step. A paper "
           f"number counts as reproduced when our mean is within "
           f"{paper.REPRODUCE_TOLERANCE:.0%} of it.", ""]
    if command:
        out += ["```", command, "```", ""]
    out += ["## Table 2: GOA on the paper's five scenarios", "",
            "| scenario | paper row | runs | success | paper straight | our straight | "
            "our shortest | paper path | our path mean ± std | / shortest | path | "
            "paper arrival | our arrival mean ± std | arrival | plan ms p50 / p99 |",
            "|" + "---|" * 15]
    for scen, p in paper.TABLE2.items():
        s = s2.get(scen)
        if s is None:
            out.append(f"| {scen} | {p['row']} | 0 | – | {p['straight_distance']:.2f} | – | – | "
                       f"{p['path_length']:.2f} | not run | – | not run | "
                       f"{p['arrival_time']:.2f} | not run | not run | – |")
            continue
        sp = _f(s["shortest_path"]) if s["shortest_path"] is not None else "None (moving target)"
        out.append(f"| {scen} | {p['row']} | {s['runs']} | {_pct(s['success_rate'])} | "
                   f"{p['straight_distance']:.2f} | {_f(s['straight_distance'])} | {sp} | "
                   f"{p['path_length']:.2f} | {_pm(s['path_length_mean'], s['path_length_std'])} | "
                   f"{_f(s['ratio_shortest_mean'], 3)} | "
                   f"{paper.compare(s['path_length_mean'], p['path_length'])} | "
                   f"{p['arrival_time']:.2f} | {_pm(s['arrival_time_mean'], s['arrival_time_std'])} | "
                   f"{paper.compare(s['arrival_time_mean'], p['arrival_time'])} | "
                   f"{_f(s['plan_ms_p50'], 1)} / {_f(s['plan_ms_p99'], 1)} |")
    out += ["", "Paper inconsistencies:", ""]
    out += [f"- {scen}: {p['notes']}." for scen, p in paper.TABLE2.items()]
    out += ["", "## Table 3: the planners on the comparison environment", ""]
    out += table3_section(s3) if s3 else ["Not run."]
    out += ["", "## Every figure", ""]
    for name, rows in (("Table 2", table2_rows), ("Table 3", table3_rows)):
        summ = summarise(rows)
        for scen in dict.fromkeys(s["scenario"] for s in summ):
            out += [f"### {name}: {scen}", ""] + _our_table([s for s in summ if s["scenario"] == scen]) + [""]
    return "\n".join(out) + "\n"


# --------------------------------------------------------------------------- drives
def drive_of(row: dict) -> str:
    """The robot drive an episode line ran with: its ``drive``, else a
    ``scenario:robot.drive=NAME`` --set item, else holonomic (lines before drives)."""
    if row.get("drive"):
        return str(row["drive"])
    for item in row.get("sets") or ():
        if item.replace(" ", "").startswith("scenario:robot.drive="):
            return item.split("=", 1)[1].strip()
    return "holonomic"


def _pair(a: Any, b: Any, fmt) -> str:
    return f"{fmt(a)} / {fmt(b)}"


def drive_section(holonomic_rows: list[dict], other_rows: list[dict], drive: str) -> list[str]:
    """Markdown: per scenario x planner (in the order of first appearance), the holonomic
    robot beside the ``drive`` one (success, collisions, path and arrival over the
    successful runs); rows of another drive in either list are left out."""
    h = {(s["scenario"], s["planner"]): s
         for s in summarise([r for r in holonomic_rows if drive_of(r) == "holonomic"])}
    o = {(s["scenario"], s["planner"]): s
         for s in summarise([r for r in other_rows if drive_of(r) == drive])}
    keys = list(dict.fromkeys([*h, *o]))
    lines = [f"## Differential drive: {drive} beside holonomic", "",
             f"The same scenarios, planners and seeds with the robot's drive rewritten when "
             f"the scenario is loaded (`goanav bench --drive {drive}`: forward speed and turn "
             "rate limits, heading from `start_heading_deg`, the planners' next positions "
             "followed by the tracking controller); each cell is holonomic / "
             f"{drive}. Lengths in the scenario's unit, times in simulation s, path and "
             "arrival over the successful runs.", "",
             "| scenario | planner | runs | success | collisions | timeouts | path mean | "
             "arrival mean (s) | path change |", "|" + "---|" * 9]
    if not keys:
        return lines + ["", "No runs."]
    for k in keys:
        a, b = h.get(k), o.get(k)
        g = (lambda s, key: None if s is None else s[key])
        runs = _pair(g(a, "runs"), g(b, "runs"), lambda x: "0" if x is None else str(x))
        la, lb = g(a, "path_length_mean"), g(b, "path_length_mean")
        change = f"{100 * (lb / la - 1):+.1f} %" if la and lb is not None else "–"
        lines.append(f"| {k[0]} | {k[1]} | {runs} | "
                     f"{_pair(g(a, 'success_rate'), g(b, 'success_rate'), _pct)} | "
                     f"{_pair(g(a, 'collisions'), g(b, 'collisions'), lambda x: '–' if x is None else str(x))} | "
                     f"{_pair(g(a, 'timeouts'), g(b, 'timeouts'), lambda x: '–' if x is None else str(x))} | "
                     f"{_pair(la, lb, _f)} | "
                     f"{_pair(g(a, 'arrival_time_mean'), g(b, 'arrival_time_mean'), _f)} | {change} |")
    return lines


def drive_figures(holonomic_rows: list[dict], other_rows: list[dict], drive: str,
                  dest: str | Path) -> list[Path]:
    """Comparison figures (services.evaluation.figures) with every planner twice,
    "planner/holonomic" beside "planner/DRIVE"; one figure (a row of panels per scenario)
    for the scenarios run with the same planners: DEST/drive-DRIVE-FIRSTSCENARIO.png."""
    from .figures import comparison_figure

    rows = [dict(r, planner=f"{r['planner']}/{d}", _base=r["planner"], _other=d != "holonomic")
            for d, rs in (("holonomic", holonomic_rows), (drive, other_rows))
            for r in rs if drive_of(r) == d]
    rows.sort(key=lambda r: (r["_base"], r["_other"]))
    groups: dict[tuple, list[str]] = {}
    for scen in dict.fromkeys(r["scenario"] for r in rows):
        key = tuple(sorted({r["_base"] for r in rows if r["scenario"] == scen}))
        groups.setdefault(key, []).append(scen)
    return [comparison_figure([r for r in rows if r["scenario"] in scens],
                              Path(dest) / f"drive-{drive}-{scens[0]}.png")
            for scens in groups.values()]


def _drive_dirs(items: list[str]) -> list[tuple[str, Path]]:
    """["unicycle=out/results/unicycle"] -> [("unicycle", Path(...))]; ValueError if malformed."""
    out = []
    for it in items or []:
        name, sep, d = it.partition("=")
        if not sep or not name or not d:
            raise ValueError(f"--drive {it!r}: expected NAME=DIR (DIR/table2, DIR/table3)")
        out.append((name, Path(d)))
    return out


def _rows_of(d: Path) -> list[dict]:
    """Every line of the bench output directories d/table2 and d/table3 that exist."""
    return [r for sub in ("table2", "table3") if (d / sub / "episodes.jsonl").exists()
            for r in read_rows(d / sub)]


def copy_figures(table2: str | Path, table3: str | Path, dest: str | Path) -> list[Path]:
    """Copy GOA's trajectory figure of every Table 2 scenario and every Table 3 figure
    (PNG, from the bench output's figures/) into ``dest``; the copies, in that order."""
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    picked = sorted((Path(table2) / "figures").glob("trajectory-*-goa.png"))
    t3 = sorted((Path(table3) / "figures").glob("*.png"))
    picked += [f for f in t3 if f.name.startswith("comparison-")]
    picked += [f for f in t3 if not f.name.startswith("comparison-")]
    out = []
    for f in picked:
        shutil.copyfile(f, dest / f.name)
        out.append(dest / f.name)
    return out


def figures_section(table2: str | Path, table3: str | Path, dest: str | Path,
                    md_dir: str | Path) -> str:
    """The "Pictures" section of docs/results.md, after copying the figures to ``dest``;
    image links relative to ``md_dir`` (the folder of the markdown file)."""
    files = copy_figures(table2, table3, dest)
    if not files:
        return "\n## Pictures\n\nNo figures in the bench output (run without --no-figures).\n"
    lines = ["", "## Pictures", "",
             "Trajectory figures: the successful run with the median path length of each "
             "scenario x planner (docs/figures.md says how to read them); the comparison "
             "figure: every run of every planner on the comparison environment.", ""]
    for f in files:
        rel = Path(os.path.relpath(f, md_dir)).as_posix()
        lines += [f"![{f.stem}]({rel})", ""]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m services.evaluation.report",
        description="Write docs/results.md (the paper's Tables 2 and 3, ours beside the "
                    "paper's) from goanav bench output directories.")
    ap.add_argument("--table2", required=True, metavar="DIR",
                    help="bench output of the five paper scenarios with goa (episodes.jsonl)")
    ap.add_argument("--table3", required=True, metavar="DIR",
                    help="bench output of comparison.yaml with every planner")
    ap.add_argument("--out", default="docs/results.md", metavar="FILE", help="(default %(default)s)")
    ap.add_argument("--command", help="the command that produced the runs (quoted in the file)")
    ap.add_argument("--figures", metavar="DIR", help="copy the runs' figures (GOA's trajectory "
                    "per Table 2 scenario, every Table 3 figure) into DIR and show them in the "
                    "file, linked relative to it (make results: docs/img/results)")
    ap.add_argument("--drive", action="append", default=[], metavar="NAME=DIR",
                    help="also the same runs with robot drive NAME (bench --drive NAME) in "
                         "DIR/table2 and DIR/table3: a section beside the holonomic ones")
    ap.add_argument("--drive-only", action="store_true",
                    help="write only the --drive sections (not the paper's tables)")
    a = ap.parse_args(argv)
    try:
        t2, t3 = read_rows(a.table2), read_rows(a.table3)
    except (OSError, json.JSONDecodeError) as exc:
        print(f"report: cannot read the bench output: {exc}", file=sys.stderr)
        return 2
    try:
        drives = [(n, _rows_of(d)) for n, d in _drive_dirs(a.drive)]
    except (ValueError, OSError, json.JSONDecodeError) as exc:
        print(f"report: {exc}", file=sys.stderr)
        return 2
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    if a.drive_only:
        now = _dt.datetime.now(_dt.timezone.utc)
        md = "\n".join(["# Results by robot drive", "", f"Generated {now:%Y-%m-%d %H:%M} UTC on "
                        f"{machine()}.", ""] + (["```", a.command, "```", ""] if a.command else []))
    else:
        md = results_markdown(t2, t3, a.command)
    for name, rows in drives:
        md += "\n" + "\n".join(drive_section(t2 + t3, rows, name)) + "\n"
        if a.figures:
            for f in drive_figures(t2 + t3, rows, name, a.figures):
                md += f"\n![{f.stem}]({Path(os.path.relpath(f, Path(a.out).parent)).as_posix()})\n"
    if a.figures and not a.drive_only:  # (the drive figures are above, after their section)
        md += figures_section(a.table2, a.table3, a.figures, Path(a.out).parent)
    Path(a.out).write_text(md)
    print(f"wrote {a.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
