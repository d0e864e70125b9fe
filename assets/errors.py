"""The one base class of the errors that are the user's to fix.

A `UserError` is bad input: a flag, a file, a folder, an object name, a missing download. Its
message says what to do, and `bench` prints it as one line and exits with code 2 (every other
exception is a bug and keeps its traceback). It lives in the lowest layer, `assets/`, so that the
assets, the benchmark and its CLIs can all derive from it; `grasping/` and `completion/` raise
plain ValueErrors for bad arguments, which the benchmark's CLIs check before calling them.
Each subclass also derives from the builtin it refines (ValueError, FileNotFoundError, ...).
"""

from __future__ import annotations


class UserError(Exception):
    """Bad input from the user; the message says how to fix it."""
