"""Table 4: every planner on every scenario family, with the tracker's perception and with
true perception side by side, and each failure put down to the tracker or to the planner.

    goanav bench --scenario FAMILY.yaml ... --planner all --runs 50 --out out/t4/tracked
    goanav bench --scenario FAMILY.yaml ... --planner all --runs 50 --out out/t4/truth \
        --perception truth
    python -m services.evaluation.table4 --tracked out/t4/tracked --truth out/t4/truth \
        --out docs/table4.md --figures docs/img/table4

(``make table4 FAMILIES="deploy/scenarios/a.yaml ..."`` runs all three.) True perception is
an evaluation tool only: the planner gets the true obstacles (services.evaluation.truth).

Failure split, per (scenario, planner, seed) run with both perceptions: a run that fails
with the tracker but succeeds with the truth is **tracker-caused**; one that fails with
both is **planner-caused**; one that succeeds with the tracker and fails with the truth is
counted apart (**truth-only**: the planner failed although it was told more).
"""
from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import sys
from pathlib import Path

import numpy as np

from .metrics import summarise
from .report import _f, _pct, machine, read_rows

COLUMNS = ("success", "collision", "timeout", "path / shortest", "arrival (s)", "score")


def _key(r: dict) -> tuple:
    return (r.get("scenario"), r.get("planner"), r.get("seed"), tuple(r.get("sets") or ()))


def failure_split(tracked: list[dict], truth: list[dict]) -> dict[tuple[str, str], dict[str, int]]:
    """{(scenario, planner): {paired, tracker, planner, truth_only}}: runs paired by seed
    (and --set items); a failure is any outcome but success (errors are left out)."""
    by_key = {_key(r): r for r in truth if r.get("outcome") != "error"}
    out: dict[tuple[str, str], dict[str, int]] = {}
    for r in tracked:
        t = by_key.get(_key(r))
        if t is None or r.get("outcome") == "error":
            continue
        c = out.setdefault((r["scenario"], r["planner"]),
                           {"paired": 0, "tracker": 0, "planner": 0, "truth_only": 0})
        c["paired"] += 1
        ok_tracked, ok_truth = r.get("outcome") == "success", t.get("outcome") == "success"
        if not ok_tracked:
            c["tracker" if ok_truth else "planner"] += 1
        elif not ok_truth:
            c["truth_only"] += 1
    return out


def paired_arrival(rows: list[dict], scen: str) -> tuple[str, list[tuple[str, int, float, float]]] | None:
    """Arrival on shared successes in family ``scen``: the leader L is the planner with the
    most successes (ties: the earlier mean arrival); for every other planner P with a seed
    that both finished, (P, shared seeds, P's mean arrival, L's mean arrival on those
    seeds). Means over each planner's own successes compare different runs (a planner that
    finishes only the easy seeds looks fast); this compares the same runs. None without a
    successful run."""
    done: dict[str, dict] = {}
    for r in rows:
        if r.get("scenario") == scen and r.get("outcome") == "success" \
                and isinstance(r.get("arrival_time"), (int, float)):
            done.setdefault(r["planner"], {})[(r.get("seed"), tuple(r.get("sets") or ()))] = \
                float(r["arrival_time"])
    if not done:
        return None
    lead = min(done, key=lambda p: (-len(done[p]), float(np.mean(list(done[p].values()))), p))
    out = []
    for p, arr in done.items():
        shared = sorted(set(arr) & set(done[lead]), key=str)
        if p != lead and shared:
            out.append((p, len(shared), float(np.mean([arr[k] for k in shared])),
                        float(np.mean([done[lead][k] for k in shared]))))
    return lead, out


def _paired_lines(rows: list[dict], scen: str, label: str) -> list[str]:
    got = paired_arrival(rows, scen)
    if got is None or not got[1]:
        return []
    lead, pairs = got
    out = [f"Arrival on shared successes, {label} (leader: {lead}, the most successes):", "",
           f"| planner | seeds both finished | arrival (s) | {lead} on those seeds (s) | ratio |",
           "|---|---|---|---|---|"]
    out += [f"| {p} | {n} | {a:.2f} | {b:.2f} | {a / b:.3f} |" for p, n, a, b in pairs]
    return out + [""]


def _score(rows: list[dict]) -> float | None:
    vals = [r["score"] for r in rows if isinstance(r.get("score"), (int, float))]
    return float(np.mean(vals)) if vals else None


def _cells(s: dict | None, rows: list[dict]) -> list[str]:
    if s is None:
        return ["not run"] + ["–"] * (len(COLUMNS) - 1)
    n = s["runs"] or 1
    passive = s.get("passive_collisions") or 0
    hit = _pct(s["collisions"] / n) + (f" ({passive} passive)" if passive else "")
    return [_pct(s["success_rate"]), hit, _pct(s["timeouts"] / n),
            _f(s["ratio_shortest_mean"], 3), _f(s["arrival_time_mean"]), _f(_score(rows), 3)]


def table4_markdown(tracked: list[dict], truth: list[dict], command: str | None = None,
                    figures: dict[str, str] | None = None) -> str:
    """The Table 4 page: per scenario family one table, tracked | truth, and the split."""
    st = {(s["scenario"], s["planner"]): s for s in summarise(tracked)}
    su = {(s["scenario"], s["planner"]): s for s in summarise(truth)}
    split = failure_split(tracked, truth)
    has_score = any("score" in r for r in tracked + truth)
    cols = [c for c in COLUMNS if c != "score" or has_score]
    runs = max([s["runs"] for s in list(st.values()) + list(su.values())], default=0)
    now = _dt.datetime.now(_dt.timezone.utc)
    out = ["# Table 4: planners x scenario families, tracked and true perception", "",
           f"Generated {now:%Y-%m-%d %H:%M} UTC on {machine()}; up to {runs} seeded runs per "
           "scenario x planner and perception. **tracked**: the planner gets the tracker's "
           "obstacles (as the services run). **truth**: the planner gets the true obstacles "
           "with exact velocities (evaluation only, never a service default). Collision and "
           "timeout as shares of the runs; path / shortest and arrival (simulation s) over "
           "the successful runs" + ("; score: mean of the lines' `score`." if has_score else ".")
           + " A collision is *passive* when the robot did not close in (it stood or moved "
           "away more slowly than an obstacle walking into it: `collision_kind` at_rest or "
           "overtaken, docs/world.md)."
           + " Failures: tracker-caused = failed tracked, succeeded with truth; "
           "planner-caused = failed with both; truth-only = succeeded tracked, failed with "
           "truth (runs paired by seed).", ""]
    if command:
        out += ["```", command, "```", ""]
    head = ("| planner | " + " | ".join(f"{c} tracked | {c} truth" for c in cols)
            + " | failures: tracker / planner / truth-only (of paired) |")
    scenarios = list(dict.fromkeys([k[0] for k in st] + [k[0] for k in su]))
    for scen in scenarios:
        out += [f"## {scen}", "", head, "|" + "---|" * (head.count("|") - 1)]
        planners = list(dict.fromkeys([k[1] for k in st if k[0] == scen] +
                                      [k[1] for k in su if k[0] == scen]))
        for p in planners:
            a = _cells(st.get((scen, p)), [r for r in tracked if (r["scenario"], r["planner"]) == (scen, p)])
            b = _cells(su.get((scen, p)), [r for r in truth if (r["scenario"], r["planner"]) == (scen, p)])
            pair = [f"{x} | {y}" for x, y, c in zip(a, b, COLUMNS) if c in cols]
            c = split.get((scen, p))
            fs = (f"{c['tracker']} / {c['planner']} / {c['truth_only']} (of {c['paired']})"
                  if c else "–")
            out.append(f"| {p} | " + " | ".join(pair) + f" | {fs} |")
        out.append("")
        out += _paired_lines(tracked, scen, "tracked") + _paired_lines(truth, scen, "truth")
        if figures and scen in figures:
            out += [f"![table4-{scen}]({figures[scen]})", ""]
    return "\n".join(out) + "\n"


def family_figure(scen: str, tracked: list[dict], truth: list[dict], path: str | Path) -> Path:
    """Success rate per planner, tracked beside truth (left), and the failure split of
    the paired runs (right)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker  # noqa: F401 - MaxNLocator

    st = {s["planner"]: s for s in summarise(tracked) if s["scenario"] == scen}
    su = {s["planner"]: s for s in summarise(truth) if s["scenario"] == scen}
    planners = list(dict.fromkeys(list(st) + list(su)))
    split = failure_split(tracked, truth)
    x = np.arange(len(planners))
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(max(8.0, 1.2 * len(planners) + 4), 4.2))
    rate = lambda d, p: 100 * (d[p]["success_rate"] or 0.0) if p in d else np.nan  # noqa: E731
    ax1.bar(x - 0.2, [rate(st, p) for p in planners], 0.4, label="tracked perception")
    ax1.bar(x + 0.2, [rate(su, p) for p in planners], 0.4, label="true perception")
    ax1.set(ylabel="success (% of runs)", ylim=(0, 125), yticks=range(0, 101, 20),
            title=f"{scen}: success")
    ax2.set(ylabel="failed runs (count, paired by seed)", title=f"{scen}: who caused the failures")
    bottom = np.zeros(len(planners))
    for part, label in (("tracker", "tracker-caused (truth succeeds)"),
                        ("planner", "planner-caused (truth fails too)"),
                        ("truth_only", "truth-only (tracked succeeds)")):
        v = np.array([split.get((scen, p), {}).get(part, 0) for p in planners], float)
        ax2.bar(x, v, 0.6, bottom=bottom, label=label)
        bottom += v
    ax2.set_ylim(0, max(1.0, float(bottom.max(initial=0.0))) * 1.35)
    ax2.yaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True))
    for ax in (ax1, ax2):
        ax.set_xticks(x, planners, rotation=30, ha="right")
        ax.set_xlabel("planner")
        ax.legend(fontsize=8, loc="upper center", ncol=2 if ax is ax1 else 1)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m services.evaluation.table4",
        description="Write Table 4 (every planner on every scenario family, tracked and true "
                    "perception side by side, failures split) from two goanav bench outputs.")
    ap.add_argument("--tracked", required=True, metavar="DIR", help="bench output, tracked perception")
    ap.add_argument("--truth", required=True, metavar="DIR", help="bench output, --perception truth")
    ap.add_argument("--out", default="docs/table4.md", metavar="FILE", help="(default %(default)s)")
    ap.add_argument("--figures", metavar="DIR", help="write one figure per family into DIR")
    ap.add_argument("--command", help="the command that produced the runs (quoted in the file)")
    a = ap.parse_args(argv)
    try:
        tracked, truth = read_rows(a.tracked), read_rows(a.truth)
    except (OSError, json.JSONDecodeError) as exc:
        print(f"table4: cannot read the bench output: {exc}", file=sys.stderr)
        return 2
    bad = [r for r in truth if r.get("perception") != "truth"][:1] + \
          [r for r in tracked if r.get("perception", "tracked") != "tracked"][:1]
    if bad:
        print(f"table4: {a.truth if bad[0] in truth else a.tracked}: a line with perception "
              f"{bad[0].get('perception')!r} (expected --truth to hold truth runs, --tracked "
              "tracked ones)", file=sys.stderr)
        return 2
    figures: dict[str, str] = {}
    if a.figures:
        for scen in dict.fromkeys(r["scenario"] for r in tracked + truth):
            p = family_figure(scen, tracked, truth, Path(a.figures) / f"table4-{scen}.png")
            figures[scen] = Path(os.path.relpath(p, Path(a.out).parent)).as_posix()
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(table4_markdown(tracked, truth, a.command, figures))
    print(f"wrote {a.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
