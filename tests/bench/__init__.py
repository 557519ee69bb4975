"""goanav benchmarks: ``python -m tests.bench [--quick] [--only NAME] [--json FILE]``.

Each module ``tests/bench/bench_<name>.py`` has ``run(quick: bool) -> dict`` returning its
figures. The harness (``__main__``) finds the modules with pkgutil, runs each (a failing
one is reported and the others still run) and prints one table row per figure.

Figures a ``run`` may return (keys are figure names):

* a number: one row; the unit is taken from the name's suffix (``_us``, ``_ms``, ``_s``,
  ``_ns``, ``_hz``, ``_bytes``, ``_pct``), e.g. ``{"scan_bytes": 3311}``;
* ``{"value": x, "unit": "us"}``: one row with that unit;
* a latency summary from :func:`tests.bench.stats.summary` (``p50``, ``p99``, ``mean``,
  ``n``, ``unit``): rows ``NAME.p50``, ``NAME.p99``, ``NAME.mean``, ``NAME.n``;
* any other mapping: its entries, named ``NAME.KEY``; anything else is shown as text.

Benchmarks never assert on timing: they measure and print.
"""
