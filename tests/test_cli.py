"""Every `goanav` subcommand (and sub-subcommand) answers --help."""
from __future__ import annotations

import argparse

import pytest

from services.cli import build_parser, main


def _commands(parser: argparse.ArgumentParser, prefix=()):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield prefix + (name,)
                yield from _commands(sub, prefix + (name,))


COMMANDS = list(_commands(build_parser()))


def test_the_expected_commands_exist():
    top = {c[0] for c in COMMANDS}
    assert {"up", "run", "router", "scenario", "snapshot", "eval-tracking", "replay",
            "status"} <= top
    assert ("scenario", "check") in COMMANDS


@pytest.mark.parametrize("cmd", COMMANDS, ids=" ".join)
def test_help(cmd, capsys):
    with pytest.raises(SystemExit) as info:
        main([*cmd, "--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    assert "usage: goanav " + " ".join(cmd) in out
    assert len(out.splitlines()) >= 4


def test_no_command_prints_help_and_exits_2(capsys):
    assert main([]) == 2
    assert "COMMAND" in capsys.readouterr().out


def test_no_option_states_its_default_twice():
    """Every command's --help gives an option's default at most once."""
    import contextlib
    import io

    from services.cli import _COMMANDS, main as goanav_main

    for cmd in _COMMANDS:
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf), pytest.raises(SystemExit):
            goanav_main([cmd, "--help"])
        import re

        for entry in re.split(r"\n  (?=-)", buf.getvalue()):      # one option per entry
            flat = " ".join(entry.split())
            assert flat.count("(default") <= 1, (cmd, flat)
            assert "(default: None)" not in flat and "(default: False)" not in flat, (cmd, flat)
