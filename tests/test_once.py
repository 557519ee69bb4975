"""shared.once.run_once: a loader runs once per process, and a call made while it runs
(a warm scene building the planner whose constructor calls the loader) returns at once."""
from shared.once import run_once


def test_runs_once_and_a_reentrant_call_returns_at_once():
    calls = []

    @run_once
    def load():
        calls.append("start")
        load()                      # re-entered from inside: must not recurse
        calls.append("end")

    load()
    load()
    assert calls == ["start", "end"]
