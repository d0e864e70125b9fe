"""The object catalogue: every YCB object found in a folder in the official layout, the proxies,
and the user's own objects (an objects.csv next to their meshes, see `user_table.py`).

An `ObjectSpec` is the simulator-independent description of one object (id, names, mass, friction,
mesh file). Masses are the facts of the YCB object table, shipped as `masses.csv`; objects without a
YCB mass get mesh volume x a stated material density (see `materials.py`), unless the user's table
gives their mass.

Folder layout (what the official downloader writes): `<root>/<id>/google_16k/textured.obj`; objects
that YCB never scanned at 16k faces (001_chips_can) have only the Berkeley TSDF `<id>/tsdf/...`.
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import importlib.resources
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from assets.errors import UserError
from assets.paths import objects_dir as default_objects_dir
from assets.paths import ycb_root as default_ycb_root
from assets.ycb import proxies
from assets.ycb.materials import condim_of, material_of
from assets.ycb.mesh import load_mesh_file
from assets.ycb.user_table import UserRow, UserTable, read_user_table

# The paper's ten real-robot objects (Table IV), in the paper's column order.
BENCHMARK_NAMES: tuple[str, ...] = (
    "pringles",
    "drill_box",
    "mustard",
    "mug",
    "cleanser",
    "clamp",
    "drill",
    "jello",
    "baseball",
    "pitcher_with_lid",
)

# The paper's names for YCB objects (paper-tables.md, "YCB mapping used by the project").
PAPER_ALIASES: dict[str, tuple[str, ...]] = {
    "001_chips_can": ("pringles",),
    "006_mustard_bottle": ("mustard",),
    "021_bleach_cleanser": ("cleanser", "bleach"),
    "052_extra_large_clamp": ("clamp", "clamps", "biggest_clamp"),
    "035_power_drill": ("drill",),
    "009_gelatin_box": ("jello", "jell-o", "gelatin"),
    "055_baseball": ("baseball",),
    "019_pitcher_base": ("pitcher",),
}

# Mesh files looked for in an object folder, best first. google_16k is the 16k-face Google scan;
# the TSDF files are the Berkeley scans (001_chips_can only; the shared copy has an OBJ conversion).
MESH_CANDIDATES: tuple[str, ...] = (
    "google_16k/textured.obj",
    "tsdf/nontextured.obj",
    "tsdf/textured.obj",
    "tsdf/nontextured.ply",
    "tsdf/nontextured.stl",
)

_ID_RE = re.compile(r"^(\d{3})(?:-([a-z]))?_([a-z0-9_]+)$")
FETCH_HINT = (
    "Set YCB_ROOT (or pass --ycb-root) to a folder in the official YCB layout "
    "<id>/google_16k/textured.obj, or download the objects with `bench assets fetch`."
)


class YcbNotFoundError(UserError, FileNotFoundError):
    """The YCB folder, or an object in it, is missing."""


class UnknownObjectError(UserError, KeyError):
    """A name that is neither an id, a name nor an alias of a catalogue object."""

    def __str__(self) -> str:  # KeyError would repr() the message
        return str(self.args[0])


# Where an object's mass comes from: the YCB object table, mesh volume x material density, a proxy
# estimate (proxies.py) or the user's objects.csv.
MassSource = Literal["ycb", "density", "proxy", "user"]


@dataclass(frozen=True)
class ObjectSpec:
    """One object of the catalogue. Mesh coordinates are meters in the YCB scanner frame (z up;
    a user's mesh: its own frame, z up).

    friction: MuJoCo (sliding, torsional m, rolling m). condim: MuJoCo contact dimension.
    kind: "ycb" (a scan, possibly with a user override), "proxy" or "user" (the user's mesh).
    mesh_path: the source mesh (for `pitcher_with_lid` the pitcher base scan; None for `drill_box`,
    whose mesh is a generated box). mass_source: see `MassSource`; mass_note says more.
    user_table: the objects.csv that added this object or overrode its mass or friction.
    """

    id: str
    name: str
    aliases: tuple[str, ...]
    mass_kg: float
    mass_note: str
    friction: tuple[float, float, float]
    condim: int
    material: str
    kind: Literal["ycb", "proxy", "user"]
    in_benchmark: bool
    mesh_path: Path | None
    mass_source: MassSource
    user_table: Path | None = None


@dataclass(frozen=True)
class MassEntry:
    mass_kg: float | None
    source: str


@functools.cache
def known_masses() -> dict[str, MassEntry]:
    """The YCB object table shipped with the project: id -> mass (None where YCB gives none)."""
    text = importlib.resources.files("assets.ycb").joinpath("masses.csv").read_text("utf-8")
    return {
        row["id"]: MassEntry(float(row["mass_kg"]) if row["mass_kg"] else None, row["source"])
        for row in csv.DictReader(text.splitlines())
    }


def known_ids() -> tuple[str, ...]:
    """Ids of the YCB objects the project knows (and can download), in id order."""
    return tuple(known_masses())


def normalise(name: str) -> str:
    """Lookup key: case-insensitive; spaces and hyphens count as underscores."""
    return re.sub(r"[\s\-]+", "_", name.strip().lower())


def readable_name(object_id: str) -> str:
    """`025_mug` -> `mug`; lettered sets keep their letter: `065-a_cups` -> `cups_a`."""
    match = _ID_RE.match(object_id)
    if match is None:
        raise ValueError(f"{object_id!r} is not a YCB id like 025_mug or 065-a_cups")
    _, letter, base = match.groups()
    return f"{base}_{letter}" if letter else base


def find_mesh(object_dir: Path) -> Path | None:
    """The best mesh file in a YCB object folder, or None when it has none."""
    for rel in MESH_CANDIDATES:
        if (object_dir / rel).is_file():
            return object_dir / rel
    return None


@functools.cache
def _enclosed_volume_m3(path: Path, size: int, mtime_ns: int) -> tuple[float, str]:
    mesh = load_mesh_file(path)
    if mesh.is_watertight:
        return float(mesh.volume), "mesh volume"
    return float(mesh.convex_hull.volume), "convex-hull volume (mesh not watertight)"


def _density_mass(object_id: str, mesh_path: Path, why: str) -> tuple[float, str]:
    stat = mesh_path.stat()
    volume, how = _enclosed_volume_m3(mesh_path, stat.st_size, stat.st_mtime_ns)
    mat = material_of(object_id)
    mass = volume * mat.density_kg_m3
    note = (
        f"density-based: {how} {volume * 1e6:.1f} cm3 x {mat.density_kg_m3:g} kg/m3 "
        f"({mat.name}: {mat.density_note}); {why}"
    )
    return mass, note


def _ycb_spec(object_id: str, mesh_path: Path) -> ObjectSpec:
    entry = known_masses().get(object_id)
    source: MassSource = "ycb"
    if entry is not None and entry.mass_kg is not None:
        mass, note = entry.mass_kg, entry.source
    else:
        source = "density"
        mass, note = _density_mass(
            object_id, mesh_path, entry.source if entry else "id not in the YCB mass table"
        )
    name = readable_name(object_id)
    aliases = tuple(
        a for a in dict.fromkeys((object_id, *PAPER_ALIASES.get(object_id, ()))) if a != name
    )
    mat = material_of(object_id)
    return ObjectSpec(
        id=object_id,
        name=name,
        aliases=aliases,
        mass_kg=mass,
        mass_note=note,
        friction=mat.friction,
        condim=condim_of(object_id),
        material=mat.name,
        kind="ycb",
        in_benchmark=name in BENCHMARK_NAMES or bool(set(aliases) & set(BENCHMARK_NAMES)),
        mesh_path=mesh_path,
        mass_source=source,
    )


def _proxy_specs(pitcher: ObjectSpec | None) -> list[ObjectSpec]:
    box_mat = material_of(proxies.DRILL_BOX_ID)
    specs = [
        ObjectSpec(
            id=proxies.DRILL_BOX_ID,
            name=proxies.DRILL_BOX_ID,
            aliases=("drillbox", "drill_case"),
            mass_kg=proxies.DRILL_BOX_MASS_KG,
            mass_note=proxies.DRILL_BOX_MASS_NOTE,
            friction=box_mat.friction,
            condim=condim_of(proxies.DRILL_BOX_ID),
            material=box_mat.name,
            kind="proxy",
            in_benchmark=True,
            mesh_path=None,
            mass_source="proxy",
        )
    ]
    if pitcher is not None:
        specs.append(
            ObjectSpec(
                id=proxies.PITCHER_WITH_LID_ID,
                name=proxies.PITCHER_WITH_LID_ID,
                aliases=("pitcher_lid", "lidded_pitcher"),
                mass_kg=pitcher.mass_kg + proxies.PITCHER_LID_MASS_KG,
                mass_note=(
                    f"pitcher base {pitcher.mass_kg:g} kg ({pitcher.mass_note}) + lid "
                    f"{proxies.PITCHER_LID_MASS_KG:g} kg (YCB 020_pitcher_lid, not scanned)"
                ),
                friction=pitcher.friction,
                condim=pitcher.condim,
                material=pitcher.material,
                kind="proxy",
                in_benchmark=True,
                mesh_path=pitcher.mesh_path,
                mass_source="proxy",
                user_table=pitcher.user_table,
            )
        )
    return specs


def _lookup_keys(spec: ObjectSpec) -> list[str]:
    return [normalise(k) for k in (spec.id, spec.name, *spec.aliases)]


@dataclass(frozen=True)
class Catalog:
    """The objects found in `root`, the proxies and the user's objects (from `user_table`, an
    objects.csv, when one was given); look objects up with `resolve`/`select`."""

    root: Path
    objects: tuple[ObjectSpec, ...]
    user_table: Path | None = None

    @functools.cached_property
    def _index(self) -> dict[str, ObjectSpec]:
        index: dict[str, ObjectSpec] = {}
        for spec in self.objects:
            for key in _lookup_keys(spec):
                index.setdefault(key, spec)
        return index

    def names(self) -> list[str]:
        """Readable names of all objects, in id order (proxies, then user objects, last)."""
        return [spec.name for spec in self.objects]

    def resolve(self, name: str) -> ObjectSpec:
        """The object with this id, name or alias (case-insensitive)."""
        spec = self._index.get(normalise(name))
        if spec is not None:
            return spec
        missing = _missing_known(name, self)
        if missing:
            raise YcbNotFoundError(
                f"{name!r} is YCB object {missing}, which is not in {self.root}. {FETCH_HINT}"
            )
        raise UnknownObjectError(
            f"unknown object {name!r}. Valid names: {', '.join(self.names())} "
            f"(also the ids, e.g. 025_mug, and the aliases: "
            f"{', '.join(sorted({a for s in self.objects for a in s.aliases if a != s.id}))})"
        )

    def select(self, selector: str) -> list[ObjectSpec]:
        """Objects for a selector: "all" (the paper's ten, in its order), "ycb" (every YCB object
        found), "user" (every object of the user's table) or comma-separated names/aliases/ids."""
        key = normalise(selector)
        if key == "all":
            return [self.resolve(name) for name in BENCHMARK_NAMES]
        if key == "ycb":
            return [spec for spec in self.objects if spec.kind == "ycb"]
        if key == "user":
            user = [spec for spec in self.objects if spec.kind == "user"]
            if not user:
                raise UnknownObjectError(
                    "no user objects: pass --objects-dir (or set SIM3DSGRASP_OBJECTS_DIR to) "
                    "a folder with an objects.csv of your meshes"
                )
            return user
        names = [part for part in selector.split(",") if part.strip()]
        if not names:
            raise UnknownObjectError(
                f"empty object selector {selector!r}: use all, ycb, user or names"
            )
        return list(dict.fromkeys(self.resolve(part) for part in names))


@functools.cache
def _known_name_table() -> dict[str, str | None]:
    """Lookup key -> the YCB id whose mesh it needs (None: needs none), for all known objects."""
    table: dict[str, str | None] = {
        normalise(proxies.DRILL_BOX_ID): None,
        normalise(proxies.PITCHER_WITH_LID_ID): "019_pitcher_base",
    }
    for object_id in known_ids():
        for key in (object_id, readable_name(object_id), *PAPER_ALIASES.get(object_id, ())):
            table.setdefault(normalise(key), object_id)
    return table


def _missing_known(name: str, catalog: Catalog) -> str | None:
    """The YCB id a name needs when that object is known but not in the catalogue's folder."""
    object_id = _known_name_table().get(normalise(name))
    if object_id is None or any(spec.id == object_id for spec in catalog.objects):
        return None
    return object_id


def required_ids(selector: str) -> list[str]:
    """YCB ids whose meshes a selector needs, without looking at any folder (for the downloader).

    "all" -> the benchmark objects' ids (pitcher_with_lid needs 019_pitcher_base, drill_box none);
    "ycb" -> every known id; else comma-separated names. Unknown names raise UnknownObjectError.
    """
    key = normalise(selector)
    if key == "ycb":
        return list(known_ids())
    names = list(BENCHMARK_NAMES) if key == "all" else [p for p in selector.split(",") if p.strip()]
    table = _known_name_table()
    ids: list[str] = []
    for name in names:
        if normalise(name) not in table:
            raise UnknownObjectError(
                f"unknown object {name!r}. Known YCB ids: {', '.join(known_ids())}; "
                f"proxies: {proxies.DRILL_BOX_ID}, {proxies.PITCHER_WITH_LID_ID}"
            )
        object_id = table[normalise(name)]
        if object_id is not None:
            ids.append(object_id)
    return list(dict.fromkeys(ids))


def _user_note(table: UserTable, row: UserRow) -> str:
    return f"user table {table.path}" + (f": {row.note}" if row.note else "")


def _with_friction(
    friction: tuple[float, float, float], row: UserRow
) -> tuple[float, float, float]:
    """The row's sliding coefficient with the material's torsional and rolling friction."""
    return friction if row.friction is None else (row.friction, friction[1], friction[2])


def _override_rows(base: Catalog, table: UserTable) -> dict[str, UserRow]:
    """YCB id -> the mesh-less row that overrides it, after checking each names one YCB scan."""
    rows: dict[str, UserRow] = {}
    for row in table.overrides:
        try:
            spec = base.resolve(row.name)
        except YcbNotFoundError as exc:
            raise table.error(row, f"no mesh given, so it names a YCB object, but {exc}") from None
        except UnknownObjectError:
            raise table.error(
                row,
                f"no mesh given, and it is not a YCB object in {base.root}: give the mesh of your "
                "object, or the id/name of a YCB object (`bench objects`) to override",
            ) from None
        if spec.kind != "ycb":
            raise table.error(
                row,
                f"{spec.name} is a proxy (assets/ycb/proxies.py), not a YCB scan: override the "
                "scan it is made from instead (pitcher_with_lid follows 019_pitcher_base)",
            )
        if spec.id in rows:
            raise table.error(
                row, f"line {rows[spec.id].line} already overrides {spec.id}: keep one row"
            )
        rows[spec.id] = row
    return rows


def _override(spec: ObjectSpec, row: UserRow, table: UserTable) -> ObjectSpec:
    """`spec` with the row's mass and/or friction."""
    spec = dataclasses.replace(
        spec, friction=_with_friction(spec.friction, row), user_table=table.path
    )
    if row.mass_kg is None:
        return spec
    return dataclasses.replace(
        spec, mass_kg=row.mass_kg, mass_note=_user_note(table, row), mass_source="user"
    )


def _user_spec(row: UserRow, table: UserTable, base: Catalog) -> ObjectSpec:
    """A user object, after checking that its name is not a catalogue or known YCB object's."""
    key = normalise(row.name)
    owner = base._index.get(key)
    # A known YCB object absent from the folder keeps its name: fetching it later must not clash.
    taken = owner.id if owner is not None else _known_name_table().get(key)
    if taken is not None:
        raise table.error(
            row,
            f"{row.name!r} is also a name of {taken}: give your object another name, or leave "
            "mesh empty to override that object's mass and friction",
        )
    assert row.mesh_path is not None and row.mass_kg is not None  # rows with a mesh have a mass
    # Ids the material table does not list get its defaults (plastic, condim 4).
    material = material_of(row.name)
    return ObjectSpec(
        id=row.name,
        name=row.name,
        aliases=(),
        mass_kg=row.mass_kg,
        mass_note=_user_note(table, row),
        friction=_with_friction(material.friction, row),
        condim=condim_of(row.name),
        material=material.name,
        kind="user",
        in_benchmark=False,
        mesh_path=row.mesh_path,
        mass_source="user",
        user_table=table.path,
    )


def _assemble(root: Path, found: list[ObjectSpec]) -> Catalog:
    """The YCB objects found and the proxies made from them."""
    pitcher = next((s for s in found if s.id == "019_pitcher_base"), None)
    return Catalog(root=root, objects=(*found, *_proxy_specs(pitcher)))


def load_catalog(ycb_root: Path | None = None, objects_dir: Path | None = None) -> Catalog:
    """Scan a YCB folder (default: `assets.paths.ycb_root()`) and return the catalogue, with the
    user's objects and overrides of `<objects_dir>/objects.csv` (default:
    `assets.paths.objects_dir()`, i.e. $SIM3DSGRASP_OBJECTS_DIR; none when unset).

    Raises YcbNotFoundError, saying how to get the meshes, when the folder is missing or holds no
    YCB object; UserTableError for an objects.csv that cannot be used.
    """
    root = default_ycb_root(ycb_root)
    if not root.is_dir():
        raise YcbNotFoundError(f"YCB folder {root} does not exist. {FETCH_HINT}")
    found: list[ObjectSpec] = []
    for child in sorted(root.iterdir()):
        if not (child.is_dir() and _ID_RE.match(child.name)):
            continue
        mesh = find_mesh(child)
        if mesh is not None:
            found.append(_ycb_spec(child.name, mesh))
    if not found:
        raise YcbNotFoundError(f"no YCB object meshes found in {root}. {FETCH_HINT}")
    catalog = _assemble(root, found)
    table_dir = default_objects_dir(objects_dir)
    if table_dir is None:
        return catalog
    table = read_user_table(table_dir)
    rows = _override_rows(catalog, table)
    ycb = [_override(s, rows[s.id], table) if s.id in rows else s for s in found]
    user = [_user_spec(row, table, catalog) for row in table.objects]
    return Catalog(root, (*_assemble(root, ycb).objects, *user), user_table=table.path)
