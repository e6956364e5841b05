"""The command line's argument parser: one-line errors, near-match suggestions, defaults in --help.

:class:`CliParser` is an ``argparse.ArgumentParser`` (its sub-command parsers are too) that

- prints a usage error on one line, ``vlmexplore explore: error: ... (see vlmexplore explore
  --help)``, and exits with code 2, like every other user error; an unknown option is reported by
  the sub-command that was given it, so the hint names the help that lists its options;
- answers a value outside ``choices`` with the nearest choice (``did you mean 'nbv'?``);
- accepts a value that starts with a minus sign where an option takes one, as users type it:
  ``--start -1,2`` (argparse alone reads ``-1,2`` as an unknown option; ``-1`` alone it accepts);
- shows every default in ``--help`` (``(default: 0)``; defaults that are None, False or empty are
  left out) and shows docstring markup (````name````) as plain text.
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Sequence
from typing import Any, NoReturn

from vlmexplore.util.suggest import unknown_name

# a value that begins like a negative number: -1   -1,2   -.5   -1e3,4
_NEGATIVE_VALUE = re.compile(r"-\.?[0-9]")
_RST_LITERAL = re.compile(r"``([^`]+)``")
_DEEPEST = "_cli_parser"  # namespace attribute: the innermost parser that read the command line


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Descriptions as laid out (markup removed; a single line is wrapped); every meaningful default
    after the option's help."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        default = action.default
        if (
            "%(default)" in text
            or "(default" in text
            or default is None
            or default is False
            or default == []
            or default == ""
            or default is argparse.SUPPRESS
            or not action.option_strings
            and action.nargs not in ("?", "*")
        ):
            return text
        return f"{text} (default: %(default)s)" if text else "(default: %(default)s)"

    def _format_text(self, text: str) -> str:
        return super()._format_text(_RST_LITERAL.sub(r"\1", text))

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        # a description laid out over several lines keeps its layout; one long line is wrapped
        if "\n" in text.strip():
            return super()._fill_text(text, width, indent)
        return argparse.HelpFormatter._fill_text(self, text, width, indent)


class CliParser(argparse.ArgumentParser):
    """See the module docstring."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> NoReturn:
        line = " ".join(message.split())
        self.exit(2, f"{self.prog}: error: {line} (see {self.prog} --help)\n")

    def _check_value(self, action: argparse.Action, value: Any) -> None:
        choices = action.choices
        if choices is not None and value not in choices:
            if isinstance(action, argparse._SubParsersAction):
                kind = "command"
            else:
                kind = (
                    (action.metavar if isinstance(action.metavar, str) else action.dest)
                    .replace("_", " ")
                    .lower()
                )
            raise argparse.ArgumentError(
                action, unknown_name(kind, value, [str(c) for c in choices], sort=False)
            )

    def _value_options(self) -> set[str]:
        out: set[str] = set()
        for action in self._actions:
            if action.option_strings and action.nargs != 0 and action.nargs != argparse.SUPPRESS:
                out.update(s for s in action.option_strings if s.startswith("--"))
        return out

    def _join_negative_values(self, args: list[str]) -> list[str]:
        """``--start -1,2`` -> ``--start=-1,2`` for options that take a value (before any ``--``)."""
        takes = self._value_options()
        out: list[str] = []
        i = 0
        while i < len(args):
            arg = args[i]
            if arg == "--":
                out.extend(args[i:])
                break
            nxt = args[i + 1] if i + 1 < len(args) else None
            if arg in takes and nxt is not None and _NEGATIVE_VALUE.match(nxt):
                out.append(f"{arg}={nxt}")
                i += 2
                continue
            out.append(arg)
            i += 1
        return out

    def parse_known_args(  # type: ignore[override]
        self, args: Sequence[str] | None = None, namespace: argparse.Namespace | None = None
    ) -> tuple[argparse.Namespace, list[str]]:
        argv = list(sys.argv[1:] if args is None else args)
        ns, extras = super().parse_known_args(self._join_negative_values(argv), namespace)
        if not hasattr(ns, _DEEPEST):  # the innermost sub-command's parser returns first
            setattr(ns, _DEEPEST, self)
        return ns, extras

    def parse_args(  # type: ignore[override]
        self, args: Sequence[str] | None = None, namespace: argparse.Namespace | None = None
    ) -> argparse.Namespace:
        ns, extras = self.parse_known_args(args, namespace)
        parser = vars(ns).pop(_DEEPEST, self)
        if extras:
            parser.error(f"unrecognized arguments: {' '.join(extras)}")
        return ns
