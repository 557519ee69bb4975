"""`goanav` start-up is lazy: --help imports no command module, a command only its own."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

PROBE = """
import json, sys
from services.cli import main
try:
    main(sys.argv[1:])
except SystemExit:
    pass
print(json.dumps(sorted(m for m in sys.modules if m.startswith(("services", "pydantic", "zenoh")))))
"""


def _loaded(*argv: str) -> list[str]:
    out = subprocess.run([sys.executable, "-c", PROBE, *argv], capture_output=True, text=True,
                         check=True).stdout
    return json.loads(out.splitlines()[-1])


def test_help_imports_no_command_module_nor_pydantic():
    mods = _loaded("--help")
    assert "services.cli" in mods
    assert not [m for m in mods if m.startswith(("pydantic", "zenoh", "services.evaluation",
                                                 "services.tracking", "services.launcher"))]


@pytest.mark.parametrize("argv, own, other", [
    (("bench", "--help"), "services.evaluation.cli", "services.tracking.cli"),
    (("scenario", "--help"), "services.world.cli", "services.evaluation.cli"),
])
def test_a_command_imports_its_module_only(argv, own, other):
    mods = _loaded(*argv)
    assert own in mods and other not in mods


def test_every_registered_command_is_listed_for_the_lazy_start():
    from services.cli import _COMMANDS, build_parser

    full = build_parser()
    sub = next(a for a in full._actions if a.dest == "command")
    assert set(sub.choices) == set(_COMMANDS), "a command missing from services.cli._COMMANDS"
