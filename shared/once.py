"""Once per process: the kernels' loaders (the warm scenes) run at most once.

:func:`run_once` marks a function done *before* it runs: a warm scene makes a planner or a
tracker, whose constructor calls the loader again, and that call must return at once
(``functools.cache`` would recurse there)."""
from __future__ import annotations

import functools
from typing import Callable


def run_once(fn: Callable[[], None]) -> Callable[[], None]:
    """``fn()`` the first time it is called in this process; every later call, including
    one made while it runs, does nothing."""
    done: list[bool] = []

    @functools.wraps(fn)
    def run() -> None:
        if done:
            return
        done.append(True)
        fn()
    return run
