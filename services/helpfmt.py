"""One argparse help formatter for every goanav command: an option's default is shown
once, only where it says something (not None, False or empty, and not already in the
help text)."""
from __future__ import annotations

import argparse


class DefaultsHelpFormatter(argparse.HelpFormatter):
    """``(default: X)`` appended where the help text does not already give the default."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        d = action.default
        if ("default" in text or d is argparse.SUPPRESS or d is None or d is False
                or d == [] or action.option_strings == [] or isinstance(action, argparse._HelpAction)):
            return text
        return f"{text} (default: %(default)s)"
