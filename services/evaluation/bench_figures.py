"""``goanav bench``'s figures, each drawn as soon as the episodes it needs are in.

One trajectory figure per scenario x planner (its representative run, :func:`metrics.
representative`, run again with every WorldTruth kept: the only episodes run twice) and
one comparison figure per scenario (every planner's runs). :class:`SweepFigures` is given
to :func:`sweep.run_sweep` as its ``on_group`` (groups: scenario file x planner) with a
:class:`sweep.SideTasks`: on the local process pool the sweep's own workers draw a
scenario's figures while the other scenarios' episodes still run (no second pool, no
figure phase after the sweep but the last scenario's).

    figs = SweepFigures(by_name, planners, sets, out, perception, side)
    rows = run_sweep(jobs, path, group=figure_group, on_group=figs.on_group, side=side)
    made = figs.made()            # {scenario: [paths relative to out]}, in a fixed order
"""
from __future__ import annotations

import importlib.util
import sys
from concurrent.futures import Future
from pathlib import Path
from typing import Any

PROG = "goanav bench"


def figures_module():
    """(services.evaluation.figures, None), or (None, why not) when it cannot be imported."""
    try:
        from . import figures
    except ImportError as exc:
        return None, f"services.evaluation.figures is not available ({exc}); no figures written"
    return figures, None


def figures_missing() -> str | None:
    """Why no figures can be drawn (matplotlib not installed), without importing it here."""
    if importlib.util.find_spec("matplotlib") is None:
        return ("services.evaluation.figures is not available (No module named "
                "'matplotlib'); no figures written")
    return None


def paper_for(scen: str) -> dict[str, dict[str, float]] | None:
    """The paper's numbers for a scenario as {planner: {path_length, arrival_time}}."""
    from . import paper

    if scen in paper.TABLE2:
        p = paper.TABLE2[scen]
        return {"goa": {"path_length": p["path_length"], "arrival_time": p["arrival_time"]}}
    if scen == paper.TABLE3_SCENARIO:
        return {k: {"path_length": v["path_length"], "arrival_time": v["time"]}
                for k, v in paper.TABLE3.items()}
    return None


def trajectory_task(job, scen: str, path: str) -> str:
    """Re-run ``job`` keeping every truth and draw its trajectory figure at ``path``."""
    from . import figures
    from .runner import run_job_keep

    sc, ep = run_job_keep(job)
    tag = " (true perception)" if job.perception == "truth" else ""
    tag += f" ({sc.robot.drive} robot)" if sc.robot.drive != "holonomic" else ""
    return str(figures.trajectory_figure(
        sc, ep, path, title=f"{scen} / {job.planner} / seed {job.seed}{tag}: {ep.outcome.kind}"))


def comparison_task(rows: list[dict], scen: str, path: str) -> str:
    """The comparison figure of one scenario's rows (every planner) at ``path``."""
    from . import figures

    return str(figures.comparison_figure(rows, path, paper=paper_for(scen)))


def figure_group(job) -> tuple[str, str]:
    """The sweep's group of a job for the figures: (scenario file, planner)."""
    return job.scenario_file, job.planner


class SweepFigures:
    """The figures of a sweep of ``files`` ({scenario name: file}) x ``planners``, queued on
    ``side`` as each (file, planner) group is in (:meth:`on_group`)."""

    def __init__(self, files: dict[str, str], planners: list[str], sets: tuple[str, ...],
                 out: Path, perception: str, side) -> None:
        self.name_of = {f: name for name, f in files.items()}
        self.order = list(files)
        self.planners, self.sets, self.perception, self.side = planners, sets, perception, side
        self.out, self.dir = out, out / "figures"
        self.rows: dict[str, dict[str, list[dict]]] = {}
        self.slots: dict[str, dict[int, str]] = {}   # scenario -> {0: comparison, 1+k: planner k}

    def on_group(self, key: tuple[str, str], lines: list[dict[str, Any]]) -> None:
        from .metrics import representative
        from .runner import Job

        f, planner = key
        scen = self.name_of[f]
        ok = [r for r in lines if r.get("outcome") != "error"]
        got = self.rows.setdefault(scen, {})
        got[planner] = ok
        self.dir.mkdir(parents=True, exist_ok=True)
        if ok:
            rep = representative(ok)
            job = Job(f, planner, int(rep["seed"]), self.sets, self.perception)
            path = str(self.dir / f"trajectory-{scen}-{planner}.png")
            self.side.add(trajectory_task, job, scen, path,
                          done=self._done(scen, 1 + self.planners.index(planner),
                                          f"trajectory figure of {scen}/{planner}"))
        if len(got) == len(self.planners):
            srows = [r for p in self.planners for r in got[p]]   # job order
            if srows:
                path = str(self.dir / f"comparison-{scen}.png")
                self.side.add(comparison_task, srows, scen, path,
                              done=self._done(scen, 0, f"comparison figure of {scen}"))

    def _done(self, scen: str, slot: int, what: str):
        def done(fut: Future) -> None:
            exc = fut.exception()
            if exc is not None:   # a figure must not lose the results
                print(f"{PROG}: {what} failed: {exc}", file=sys.stderr)
                return
            self.slots.setdefault(scen, {})[slot] = str(Path(fut.result()).relative_to(self.out))
        return done

    def made(self) -> dict[str, list[str]]:
        """{scenario: [figure paths relative to out]}: scenarios in file order, each its
        comparison figure first, then the planners' trajectories in planner order."""
        return {scen: [self.slots[scen][k] for k in sorted(self.slots[scen])]
                for scen in self.order if self.slots.get(scen)}
