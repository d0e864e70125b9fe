"""Fetch missing YCB objects from the official YCB server, like the official downloader does.

Archives (relative to the base URL, default OFFICIAL_BASE_URL, overridable by $YCB_BASE_URL):
    google/<id>_google_16k.tgz                   -> <id>/google_16k/textured.obj ...
    berkeley/<id>/<id>_berkeley_meshes.tgz       -> <id>/tsdf/..., <id>/poisson/...
The Berkeley archive is used only for objects with no google_16k scan (001_chips_can).
Each archive is downloaded to a temporary file, checked member by member (no absolute paths, no
"..", no links, everything under <id>/), extracted into a temporary folder and moved into place, so
an interrupted download never leaves a half object in the YCB folder.
"""

from __future__ import annotations

import os
import shutil
import tarfile
import tempfile
import urllib.error
import urllib.request
from collections.abc import Iterable
from pathlib import Path, PurePosixPath

from tqdm import tqdm

from assets.errors import UserError
from assets.paths import ycb_root as default_ycb_root
from assets.ycb.catalog import UnknownObjectError, find_mesh, known_ids

OFFICIAL_BASE_URL = "http://ycb-benchmarks.s3-website-us-east-1.amazonaws.com/data/"
BASE_URL_ENV = "YCB_BASE_URL"
BERKELEY_ONLY: frozenset[str] = frozenset({"001_chips_can"})
_TIMEOUT_S = 60.0
_CHUNK = 1 << 16


class YcbDownloadError(UserError, RuntimeError):
    """A download or an archive failed; the message names the URL and the offline alternative."""


def archive_url(object_id: str, base_url: str | None = None) -> str:
    """Official archive URL of one object (base: argument, then $YCB_BASE_URL, then official)."""
    base = base_url or os.environ.get(BASE_URL_ENV) or OFFICIAL_BASE_URL
    base = base if base.endswith("/") else base + "/"
    if object_id in BERKELEY_ONLY:
        return f"{base}berkeley/{object_id}/{object_id}_berkeley_meshes.tgz"
    return f"{base}google/{object_id}_google_16k.tgz"


def _download(url: str, dest: Path, progress: bool) -> None:
    try:
        with urllib.request.urlopen(url, timeout=_TIMEOUT_S) as response, dest.open("wb") as out:
            size = int(response.headers.get("Content-Length") or 0) or None
            with tqdm(
                total=size,
                unit="B",
                unit_scale=True,
                desc=url.rsplit("/", 1)[-1],
                disable=not progress,
                leave=False,
            ) as bar:
                while chunk := response.read(_CHUNK):
                    out.write(chunk)
                    bar.update(len(chunk))
    except (urllib.error.URLError, OSError) as exc:
        raise YcbDownloadError(
            f"could not download {url}: {exc}. Without network access, download the YCB objects "
            f"on another machine (official layout <id>/google_16k/textured.obj) and point YCB_ROOT "
            f"(or --ycb-root) at that folder; a mirror can be set with ${BASE_URL_ENV}."
        ) from exc


def _safe_members(archive: tarfile.TarFile, object_id: str, url: str) -> list[tarfile.TarInfo]:
    """The archive's members, refusing anything that could land outside `<id>/`."""
    members = archive.getmembers()
    for member in members:
        path = PurePosixPath(member.name)
        bad = (
            path.is_absolute()
            or ".." in path.parts
            or not (member.isfile() or member.isdir())
            or path.parts[:1] != (object_id,)
        )
        if bad:
            raise YcbDownloadError(f"refusing archive {url}: unsafe member {member.name!r}")
    return members


def _install(archive_path: Path, object_id: str, root: Path, url: str) -> None:
    """Extract into a temporary folder under root, then move the object folder into place."""
    with tempfile.TemporaryDirectory(prefix=f".tmp-{object_id}-", dir=root) as tmp:
        try:
            with tarfile.open(archive_path, "r:*") as archive:
                for member in _safe_members(archive, object_id, url):
                    target = Path(tmp, *PurePosixPath(member.name).parts)
                    if member.isdir():
                        target.mkdir(parents=True, exist_ok=True)
                        continue
                    target.parent.mkdir(parents=True, exist_ok=True)
                    source = archive.extractfile(member)
                    if source is None:
                        raise YcbDownloadError(f"{url}: cannot read {member.name!r}")
                    with source, target.open("wb") as out:
                        shutil.copyfileobj(source, out)
        except tarfile.TarError as exc:
            raise YcbDownloadError(f"{url} is not a valid .tgz archive: {exc}") from exc
        staged, final = Path(tmp, object_id), root / object_id
        if find_mesh(staged) is None:
            raise YcbDownloadError(f"archive {url} has no mesh for {object_id}")
        final.mkdir(exist_ok=True)
        # Move each variant folder (google_16k, tsdf, ...) atomically; keep any that exist.
        for child in staged.iterdir():
            if not (final / child.name).exists():
                os.replace(child, final / child.name)
        if find_mesh(final) is None:
            raise YcbDownloadError(
                f"{final} already has folders without a usable mesh: remove it and fetch again"
            )


def ensure_objects(
    ids: Iterable[str],
    ycb_root: Path | None = None,
    base_url: str | None = None,
    progress: bool = True,
) -> list[Path]:
    """Make sure each YCB id has a mesh in the YCB folder, downloading the missing ones.

    Returns the object folders `<ycb_root>/<id>`, in the order of `ids`. Objects that already have
    a mesh are not downloaded again.
    """
    root = default_ycb_root(ycb_root)
    known = set(known_ids())
    folders: list[Path] = []
    for object_id in ids:
        if object_id not in known:
            raise UnknownObjectError(
                f"unknown YCB id {object_id!r}. Known ids: {', '.join(known_ids())}"
            )
        folder = root / object_id
        if find_mesh(folder) is None:
            root.mkdir(parents=True, exist_ok=True)
            url = archive_url(object_id, base_url)
            with tempfile.TemporaryDirectory(prefix=".download-", dir=root) as tmp:
                archive = Path(tmp, "archive.tgz")
                _download(url, archive, progress)
                _install(archive, object_id, root, url)
        folders.append(folder)
    return folders
