"""The user's object table: `objects.csv` in a folder, next to the user's own meshes.

    name,mesh,mass_kg,friction,note
    widget,meshes/widget.stl,0.120,0.7,weighed on a kitchen scale
    master_chef_can,,0.414,,YCB value; the hollow can is not a solid of tin

A row with a mesh adds an object of the user's: `mesh` is a path relative to the folder (.obj, .stl
or .ply, in meters, z up; the build recentres it on the table), `mass_kg` is required, and `name`
becomes its id (lowercase letters, digits, underscores). A row without a mesh overrides the mass
and/or friction of the YCB object with that id, name or alias: that is how a density-based mass
(mesh volume x density, badly wrong for hollow objects) is replaced by a weighed one.

friction: MuJoCo's sliding coefficient (torsional and rolling friction stay those of the object's
material); empty keeps the default. note (optional column): free text shown with the mass source.

This module reads and checks the file; `catalog.load_catalog` merges it with the YCB objects.
"""

from __future__ import annotations

import csv
import functools
import hashlib
import math
import re
from dataclasses import dataclass
from pathlib import Path

from assets.errors import UserError
from assets.ycb.mesh import MeshFileError, load_mesh_file

TABLE_NAME = "objects.csv"
REQUIRED_COLUMNS: tuple[str, ...] = ("name", "mesh", "mass_kg", "friction")
OPTIONAL_COLUMNS: tuple[str, ...] = ("note",)
MESH_SUFFIXES: tuple[str, ...] = (".obj", ".stl", ".ply")
# Object selectors of `bench run --objects`: an object of that name could not be selected.
RESERVED_NAMES: frozenset[str] = frozenset({"all", "ycb", "user"})
# Longest side of a graspable object; outside this range a mesh is almost surely not in meters.
MIN_EXTENT_M = 0.01
MAX_EXTENT_M = 1.0

_NAME_RE = re.compile(r"^[a-z0-9][a-z0-9_]*$")
_HEADER = ",".join(REQUIRED_COLUMNS) + "[," + ",".join(OPTIONAL_COLUMNS) + "]"


class UserTableError(UserError, ValueError):
    """An object table that cannot be used; the message names the file, the line and the fix."""


@dataclass(frozen=True)
class UserRow:
    """One row of the table. mesh_path: absolute, None for an override of a YCB object;
    mass_kg (kg) and friction (sliding coefficient): None = keep the default."""

    line: int
    name: str
    mesh_path: Path | None
    mass_kg: float | None
    friction: float | None
    note: str


@dataclass(frozen=True)
class UserTable:
    """A checked objects.csv: `path` is the file, `rows` its rows in file order."""

    path: Path
    rows: tuple[UserRow, ...]

    @property
    def objects(self) -> tuple[UserRow, ...]:
        """Rows with a mesh: the user's own objects."""
        return tuple(row for row in self.rows if row.mesh_path is not None)

    @property
    def overrides(self) -> tuple[UserRow, ...]:
        """Rows without a mesh: mass/friction overrides of YCB objects."""
        return tuple(row for row in self.rows if row.mesh_path is None)

    def error(self, row: UserRow, problem: str) -> UserTableError:
        """A one-line error about `row` (for the catalogue's checks of names against YCB)."""
        return UserTableError(f"{self.path} line {row.line} ({row.name}): {problem}")

    def sha256(self) -> str:
        """Hex digest of the table and of the mesh files it names: what its objects depend on."""
        h = hashlib.sha256(self.path.read_bytes())
        for row in self.rows:
            if row.mesh_path is not None:
                h.update(hashlib.sha256(row.mesh_path.read_bytes()).digest())
        return h.hexdigest()


def read_user_table(folder: Path) -> UserTable:
    """Read and check `<folder>/objects.csv` (see the module docstring for the format).

    Raises UserTableError for a missing folder or file, missing or unknown columns, a bad number,
    a missing/unreadable mesh or one not in meters, a bad or duplicate name.
    """
    folder = Path(folder).expanduser().resolve()
    path = folder / TABLE_NAME
    if not folder.is_dir():
        raise UserTableError(
            f"objects folder {folder} does not exist: pass --objects-dir (or set "
            f"SIM3DSGRASP_OBJECTS_DIR to) a folder holding {TABLE_NAME}"
        )
    if not path.is_file():
        raise UserTableError(f"{path} not found: write it with the header {_HEADER}")
    with path.open(newline="", encoding="utf-8-sig") as f:  # -sig: spreadsheets write a BOM
        reader = csv.DictReader(f, skipinitialspace=True)
        header = [(c or "").strip().lower() for c in reader.fieldnames or ()]
        _check_header(path, header)
        reader.fieldnames = header
        rows = [
            _row(path, folder, reader.line_num, cells)
            for cells in reader
            if any((v or "").strip() for k, v in cells.items() if k is not None)
        ]
    seen: dict[str, int] = {}
    for row in rows:
        if row.mesh_path is not None and row.name in seen:
            raise UserTableError(
                f"{path} line {row.line}: name {row.name!r} is already used on line "
                f"{seen[row.name]}: give each object its own name"
            )
        seen.setdefault(row.name, row.line)
    return UserTable(path, tuple(rows))


def _check_header(path: Path, header: list[str]) -> None:
    missing = [c for c in REQUIRED_COLUMNS if c not in header]
    unknown = [c for c in header if c not in REQUIRED_COLUMNS + OPTIONAL_COLUMNS]
    if missing or unknown:
        problem = f"missing column(s) {', '.join(missing)}" if missing else ""
        problem += "; " if missing and unknown else ""
        problem += f"unknown column(s) {', '.join(unknown)}" if unknown else ""
        raise UserTableError(f"{path}: {problem}: the header must be {_HEADER}")


def _row(path: Path, folder: Path, line: int, cells: dict[str | None, str | None]) -> UserRow:
    """One checked row; `line` is the file line it ends on."""
    name = (cells.get("name") or "").strip()
    where = f"{path} line {line}" + (f" ({name})" if name else "")
    if None in cells:
        raise UserTableError(f"{where}: more cells than the header: quote cells that hold commas")
    if not name:
        raise UserTableError(f"{where}: name is empty: give the object's name")
    mesh_text = (cells.get("mesh") or "").strip()
    mass = _number(where, "mass_kg", cells.get("mass_kg"))
    friction = _number(where, "friction", cells.get("friction"))
    mesh_path = None
    if mesh_text:
        _check_new_name(where, name)
        if mass is None:
            raise UserTableError(f"{where}: mass_kg is empty: give the object's mass in kg")
        mesh_path = _check_mesh(where, folder / mesh_text)
    elif mass is None and friction is None:
        raise UserTableError(
            f"{where}: no mesh, mass_kg or friction: give a mesh to add an object, or a mass_kg "
            "and/or friction to override those of a YCB object"
        )
    note = (cells.get("note") or "").strip()
    return UserRow(line, name, mesh_path, mass, friction, note)


def _number(where: str, column: str, text: str | None) -> float | None:
    """A positive finite number, or None for an empty cell."""
    text = (text or "").strip()
    if not text:
        return None
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        unit = " (kg)" if column == "mass_kg" else ""
        raise UserTableError(f"{where}: {column} {text!r} must be a positive number{unit}")
    return value


def _check_new_name(where: str, name: str) -> None:
    if not _NAME_RE.match(name):
        raise UserTableError(
            f"{where}: name {name!r} must be lowercase letters, digits and underscores "
            "(it becomes the object id and a folder name)"
        )
    if name in RESERVED_NAMES:
        raise UserTableError(
            f"{where}: name {name!r} is an object selector ({', '.join(sorted(RESERVED_NAMES))}): "
            "give the object another name"
        )


def _check_mesh(where: str, mesh_path: Path) -> Path:
    """The mesh file, resolved, after checking that it loads and is sized in meters."""
    mesh_path = mesh_path.resolve()
    if mesh_path.suffix.lower() not in MESH_SUFFIXES:
        raise UserTableError(
            f"{where}: mesh {mesh_path.name} is not one of {', '.join(MESH_SUFFIXES)}: convert it"
        )
    if not mesh_path.is_file():
        raise UserTableError(f"{where}: mesh {mesh_path} not found (give paths from the folder)")
    stat = mesh_path.stat()
    try:
        extent = _longest_side_m(mesh_path, stat.st_size, stat.st_mtime_ns)
    except MeshFileError:
        raise UserTableError(
            f"{where}: mesh {mesh_path} is not a readable triangle mesh: export it again"
        ) from None
    problem = not_in_meters(extent)
    if problem:
        raise UserTableError(f"{where}: mesh {mesh_path.name} {problem}")
    return mesh_path


def not_in_meters(extent: float) -> str:
    """'' when an object whose longest side is `extent` file units is plausibly in meters, else
    the one-line reason and fix (the one units rule of objects.csv meshes and `bench detect
    --cloud` files)."""
    if MIN_EXTENT_M <= extent <= MAX_EXTENT_M:
        return ""
    return (
        f"is {extent:g} units long, outside {MIN_EXTENT_M:g}..{MAX_EXTENT_M:g} m: "
        "export it in meters (not mm or cm)"
    )


@functools.cache
def _longest_side_m(path: Path, size: int, mtime_ns: int) -> float:
    """Longest side of the mesh's bounding box (file units); cached per file version because
    every catalogue load (one per benchmark job) checks the table again."""
    return float(load_mesh_file(path).extents.max())
