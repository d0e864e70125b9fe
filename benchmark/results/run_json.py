"""run.json: what a run folder was made with (versions, fingerprint, method file hashes, the
arguments a resume reuses), and the rules that decide whether new trials may join its table.
"""

from __future__ import annotations

import contextlib
import json
import platform
import sys
from collections.abc import Sequence
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

from benchmark.results.run_folder import RUN_JSON, RunError

VERSIONED_PACKAGES = ("mujoco", "torch", "numpy", "sim3dsgrasp", "mink", "scipy", "numba")


def read_run_json(out_dir: Path) -> dict[str, Any]:
    """The run.json of out_dir ({} when there is none yet)."""
    path = Path(out_dir) / RUN_JSON
    return json.loads(path.read_text()) if path.exists() else {}


def is_complete(out_dir: Path, methods: Sequence[str], trials: int) -> bool:
    """run.json of out_dir says complete, for at least `methods` (specs or names: a plug-in
    `name=module:factory` counts by its name) at `trials` trials per object."""
    meta = read_run_json(out_dir)
    names = {m["name"] for m in meta.get("methods", [])}
    return (
        meta.get("status") == "complete"
        and {spec.partition("=")[0] for spec in methods} <= names
        and meta.get("trials_per_object") == trials
    )


def command_as_typed(argv: Sequence[str]) -> list[str]:
    """argv as one would type it again, with no path of this machine in the program's place: an
    installed program by its name (`bench`, not the venv's absolute path), a script as `python
    <its path relative to the current folder>`. The arguments stay as given."""
    if not argv:
        return []
    head, *rest = argv
    if not head.endswith(".py"):
        return [Path(head).name, *rest]
    script = Path(head)
    with contextlib.suppress(ValueError):
        script = script.resolve().relative_to(Path.cwd().resolve())
    return ["python", str(script), *rest]


def versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for name in VERSIONED_PACKAGES:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = "not installed"
    return out


def version_changes(before: dict[str, str]) -> list[str]:
    """'name old -> new' for each package whose version differs from run.json's `before`."""
    now = versions()
    return [f"{k} {before[k]} -> {now.get(k)}" for k in sorted(before) if before[k] != now.get(k)]


def warn_other_versions(out_dir: Path, before: dict[str, str]) -> None:
    """Tell the user when a resumed folder was made with other package versions: outcomes depend
    on them (mujoco 4.2.0 instead of 4.1.0 changed 12 of the default table's 200 outcomes), so the
    table would mix two."""
    changed = version_changes(before)
    if changed:
        print(
            f"bench: warning: {out_dir} was made with other versions ({', '.join(changed)}); "
            "its trials and the new ones may not be comparable (constraints.txt pins the "
            "versions of the committed results)",
            file=sys.stderr,
        )


_ABSENT = object()  # a field one of two configurations lacks


def _short(value: Any) -> str:
    text = "(none)" if value is _ABSENT else repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _leaves(value: Any, prefix: str = "") -> dict[str, Any]:
    """A nested dict as dotted field -> value (anything else is one leaf)."""
    if not isinstance(value, dict) or not value:
        return {prefix: value}
    out: dict[str, Any] = {}
    for k, v in value.items():
        out.update(_leaves(v, f"{prefix}.{k}" if prefix else str(k)))
    return out


def _differences(before: Any, now: Any, shown: int = 3) -> str:
    """The fields of two configurations that differ, in one line: the first `shown` with their
    values (run.json's, then this run's), the rest by name."""
    old, new = _leaves(before), _leaves(now)
    fields = [f for f in dict.fromkeys([*old, *new]) if old.get(f, _ABSENT) != new.get(f, _ABSENT)]
    head = [
        f"{f} {_short(old.get(f, _ABSENT))} -> {_short(new.get(f, _ABSENT))}".strip()
        for f in fields[:shown]
    ]
    rest = f"; {len(fields) - shown} more differ: {', '.join(fields[shown:])}"
    return ", ".join(head) + (rest if len(fields) > shown else "")


def check_compatible(
    previous: dict[str, Any],
    fingerprint: dict[str, Any],
    hashes: dict[str, dict[str, str]],
    fix: str = "use a new --out folder",
) -> None:
    """Refuse to resume when the configuration changed, or a method's files did (hashes: method
    name -> the sha256 of the files it loads; a method new to the folder brings its own); `fix`
    ends the message (`bench replay` has its own)."""
    for key, value in fingerprint.items():
        before = previous.get("fingerprint", {}).get(key)
        if before != value:
            raise RunError(
                f"the run folder was made with another {key} configuration "
                f"({_differences(before, value)}): its trials would not be comparable; {fix}"
            )
    for name, before in previous.get("artefacts_sha256", {}).items():
        if not isinstance(before, dict):
            raise RunError(f"the run folder was made by an older version: {fix}")
        now = hashes.get(name, {})
        for path, digest in before.items():
            if path in now and now[path] != digest:
                raise RunError(
                    f"{path} (used by {name}) changed since the run folder was made (sha256 "
                    f"{digest[:12]} -> {now[path][:12]}): {fix}"
                )
            if now and path not in now:
                raise RunError(
                    f"method {name} now loads {sorted(now)} instead of {path}: its trials would "
                    f"not be comparable; {fix}"
                )


def plan_of(meta: dict[str, Any]) -> dict[str, Any]:
    """The folder's plan: every object ({"id", "label"}), method ({"spec", "name",
    "description"}) and the most poses per object ever asked for into it (run.json's `plan`; a
    folder from before plans has its last invocation's)."""
    if "plan" in meta:
        return meta["plan"]
    keys = ("objects", "trials_per_object", "methods")
    return {k: meta[k] for k in keys}


def merged_plan(previous: dict[str, Any], now: dict[str, Any]) -> dict[str, Any]:
    """The plan of a folder (run.json `previous`, {} for a new one) after an invocation asking for
    the plan `now`: a resume with fewer objects, methods or poses keeps the others."""
    if not previous:
        return now
    before = plan_of(previous)

    def union(key: str, id_key: str) -> list[dict[str, Any]]:
        merged = {item[id_key]: item for item in before[key]}
        merged.update({item[id_key]: item for item in now[key]})
        return list(merged.values())

    return {
        "objects": union("objects", "id"),
        "trials_per_object": max(before["trials_per_object"], now["trials_per_object"]),
        "methods": union("methods", "name"),
    }


def planned_trials(
    plan: dict[str, Any], seed: int, trials_per_object: int | None = None
) -> set[tuple[str, int, int, str]]:
    """The (object_id, pose, seed, method) keys of `plan` (trials_per_object: instead of its)."""
    poses = trials_per_object or plan["trials_per_object"]
    return {
        (o["id"], p, seed, m["name"])
        for o in plan["objects"]
        for p in range(poses)
        for m in plan["methods"]
    }


Identity = dict[str, str]  # {"source": ..., "code_sha256": ...} (registry.method_identity)


def _described(source: str) -> str:
    return "the built-in method" if source == "built-in" else f"the plug-in {source}"


def check_identities(
    before: dict[str, Identity], now: dict[str, Identity], fix: str = "use a new --out folder"
) -> None:
    """Refuse a method whose name this folder's rows already give another method (another source,
    or a plug-in whose code changed): its rows would pass as the other's."""
    for name, identity in now.items():
        old = before.get(name)
        if old is None:
            continue
        if old["source"] != identity["source"]:
            raise RunError(
                f"method {name!r} of this folder is {_described(old['source'])}, now "
                f"{_described(identity['source'])}: give one of them another name, or {fix}"
            )
        old_code, new_code = old.get("code_sha256"), identity.get("code_sha256")
        if old_code and new_code and old_code != new_code:
            raise RunError(
                f"method {name!r}: the code of {identity['source']} changed since the folder was "
                f"made (sha256 {old_code[:12]} -> {new_code[:12]}): its rows would not be "
                f"comparable; {fix}"
            )


def resume_arguments(out_dir: Path) -> dict[str, Any]:
    """objects, trials, methods (the folder's whole plan), seed, objects_dir and the conditions
    (hand_search, samples, depth_noise, calibration_error) of the run in out_dir (for `bench run
    --resume`; a folder from before hand searches had names used GPD's, "gpd"; one from before
    the other conditions, their defaults)."""
    run_json = Path(out_dir) / RUN_JSON
    if not run_json.is_file():
        raise RunError(f"--resume: {run_json} not found; start the run without --resume")
    meta = json.loads(run_json.read_text())
    user_objects = meta["fingerprint"].get("objects_dir")
    plan = plan_of(meta)
    return {
        "objects": ",".join(o["id"] for o in plan["objects"]),
        "trials": int(plan["trials_per_object"]),
        "methods": tuple(m["spec"] for m in plan["methods"]),
        "seed": int(meta["seed"]),
        "objects_dir": Path(user_objects["path"]) if user_objects else None,
        "hand_search": meta.get("hand_search", "gpd"),
        "samples": meta.get("samples"),
        "depth_noise": meta.get("depth_noise", "d430"),
        "calibration_error": meta.get("calibration_error"),
    }
