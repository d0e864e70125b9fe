"""Generated blocks in hand-written pages: the lines between `<!-- begin: NAME -->` and
`<!-- end: NAME -->` are a command's output, rewritten by that command (e.g. `bench leaderboard
table` writes the leaderboard into README.md and docs/results.md) and checked by
tests/test_docs.py, so a page never shows a table older than its files."""

from __future__ import annotations

from pathlib import Path

from assets.errors import UserError


class DocBlockError(UserError, ValueError):
    """A page's markers of a generated block are broken (one without the other, or twice)."""


def _markers(name: str) -> tuple[str, str]:
    return f"<!-- begin: {name} -->", f"<!-- end: {name} -->"


def _span(text: str, name: str, where: str) -> tuple[int, int] | None:
    """Where the block's body starts and ends in `text`, None when the page has no such block."""
    begin, end = _markers(name)
    counts = text.count(begin), text.count(end)
    if counts == (0, 0):
        return None
    if counts != (1, 1) or text.index(begin) > text.index(end):
        raise DocBlockError(
            f"{where}: the block {name!r} needs one {begin!r} line and, after it, one {end!r} line"
        )
    return text.index(begin) + len(begin) + 1, text.index(end)


def read_block(text: str, name: str, where: str = "the page") -> str | None:
    """The body of block `name` (without its marker lines), None when the page has none."""
    span = _span(text, name, where)
    return None if span is None else text[span[0] : span[1]]


def write_block(path: Path, name: str, body: str) -> bool:
    """Replace the body of block `name` in the page at `path` by `body`; False (the page left
    as it is) when the page has no such block."""
    text = path.read_text()
    span = _span(text, name, str(path))
    if span is None:
        return False
    body = body if body.endswith("\n") else body + "\n"
    path.write_text(text[: span[0]] + body + text[span[1] :])
    return True
