"""docs/cli.md, written from `bench`'s own argument parser so that the page cannot drift from the
code (tests/test_docs.py checks that the committed page equals this output):

    python -m benchmark.cli.docs > docs/cli.md
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterator

from benchmark.cli.main import build_parser

WIDTH = 100  # usage lines are wrapped here whatever the terminal's width
HEADER = """\
# `bench` command reference

Every command and flag of `bench`, generated from its argument parser (do not edit by hand:
`python -m benchmark.cli.docs > docs/cli.md`; tests/test_docs.py checks it). Exit codes: 0 ok,
1 the job ran but failed, 2 bad input, with a message that says what to do. The
[README](../README.md) shows the commands in use.
"""


def _subcommands(
    parser: argparse.ArgumentParser,
) -> Iterator[tuple[argparse.ArgumentParser, str | None]]:
    """(parser, one-line help) of every leaf command under `parser`, depth first, in the order
    the parser lists them."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {a.dest: a.help for a in action._choices_actions}
            for name, sub in action.choices.items():
                if any(isinstance(a, argparse._SubParsersAction) for a in sub._actions):
                    yield from _subcommands(sub)
                else:
                    yield sub, helps.get(name)


def _cell(text: object) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _value(action: argparse.Action) -> str:
    """What a flag takes: its choices, its metavar, or nothing for a switch."""
    if action.nargs == 0:
        return ""
    if action.choices is not None:
        return "{" + ",".join(str(c) for c in action.choices) + "}"
    metavar = action.metavar or (action.dest if not action.option_strings else action.dest.upper())
    suffix = {"+": " ...", "*": " ...", "?": " (optional)"}.get(str(action.nargs), "")
    return f"{metavar}{suffix}"


def _default(action: argparse.Action) -> str:
    default = action.default
    if default in (None, False, argparse.SUPPRESS) or action.nargs == 0:
        return ""
    if isinstance(default, list | tuple):
        return ",".join(str(d) for d in default)
    return str(default)


def _help(action: argparse.Action, prog: str) -> str:
    """The flag's help with argparse's %(...)s fields filled in, as `--help` prints it."""
    if not action.help:
        return ""
    fields = {**vars(action), "prog": prog}
    if action.choices is not None:
        fields["choices"] = ", ".join(str(c) for c in action.choices)
    return action.help % fields


def command_section(parser: argparse.ArgumentParser, summary: str | None) -> str:
    """One command: its usage, its description and a table of its arguments."""
    parser.formatter_class = lambda prog: argparse.HelpFormatter(prog, width=WIDTH)
    lines = [f"## `{parser.prog}`", ""]
    text = parser.description or summary
    if text:
        lines += [text, ""]
    lines += ["```", parser.format_usage().strip(), "```", ""]
    rows = [a for a in parser._actions if not isinstance(a, argparse._HelpAction)]
    if rows:
        lines += ["| argument | value | default | what |", "|---|---|---|---|"]
        for action in rows:
            name = ", ".join(f"`{s}`" for s in action.option_strings) or f"`{action.dest}`"
            value = _value(action)
            cells = [
                name,
                f"`{_cell(value)}`" if value else "",
                f"`{_cell(_default(action))}`" if _default(action) else "",
                _cell(_help(action, parser.prog)),
            ]
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def cli_markdown() -> str:
    """The whole of docs/cli.md, the same on every machine (no help text names a machine's
    folder: tests/test_docs.py checks both)."""
    commands = list(_subcommands(build_parser()))
    contents = [f"- [`{sub.prog}`](#{_anchor(sub.prog)})" for sub, _ in commands]
    sections = [command_section(sub, summary) for sub, summary in commands]
    return "\n".join([HEADER, *contents, "", *sections]).rstrip() + "\n"


def _anchor(prog: str) -> str:
    """GitHub's heading anchor of `## \\`prog\\``: lowercase, spaces to dashes, no backticks."""
    return prog.lower().replace(" ", "-")


def main() -> int:
    sys.stdout.write(cli_markdown())
    return 0


if __name__ == "__main__":
    sys.exit(main())
