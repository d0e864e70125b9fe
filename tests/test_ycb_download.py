"""The YCB downloader against a local HTTP server that serves archives in the official layout."""

from __future__ import annotations

import functools
import http.server
import io
import tarfile
import threading
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from assets.ycb.catalog import UnknownObjectError, load_catalog
from assets.ycb.download import YcbDownloadError, archive_url, ensure_objects

GOOGLE_IDS = ("062_dice", "009_gelatin_box")


def _tgz(dest: Path, files: dict[str, Path | bytes]) -> None:
    """Write a .tgz whose members are archive name -> file to copy (or raw bytes)."""
    dest.parent.mkdir(parents=True, exist_ok=True)
    with tarfile.open(dest, "w:gz") as archive:
        for name, source in files.items():
            if isinstance(source, Path):
                archive.add(source, arcname=name)
            else:
                info = tarfile.TarInfo(name)
                info.size = len(source)
                archive.addfile(info, io.BytesIO(source))


@dataclass
class Server:
    base_url: str
    requests: list[str] = field(default_factory=list)


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory, ycb_root: Path) -> Iterator[Server]:
    """Serve official-layout archives built from the shared YCB folder on 127.0.0.1."""
    www = tmp_path_factory.mktemp("www")
    for object_id in GOOGLE_IDS:
        src = ycb_root / object_id / "google_16k"
        _tgz(
            www / "google" / f"{object_id}_google_16k.tgz",
            {f"{object_id}/google_16k/{f.name}": f for f in src.iterdir()},
        )
    chips = ycb_root / "001_chips_can" / "tsdf" / "nontextured.obj"
    _tgz(
        www / "berkeley" / "001_chips_can" / "001_chips_can_berkeley_meshes.tgz",
        {"001_chips_can/tsdf/nontextured.obj": chips, "001_chips_can/poisson/README": b"x"},
    )
    _tgz(
        www / "google" / "003_cracker_box_google_16k.tgz",
        {"003_cracker_box/google_16k/textured.obj": b"v 0 0 0\n", "../escaped.txt": b"gotcha"},
    )
    requests: list[str] = []

    class Handler(http.server.SimpleHTTPRequestHandler):
        def log_message(self, format: str, *args: object) -> None:
            requests.append(self.path)

    httpd = http.server.ThreadingHTTPServer(
        ("127.0.0.1", 0), functools.partial(Handler, directory=str(www))
    )
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    try:
        yield Server(f"http://127.0.0.1:{httpd.server_address[1]}/", requests)
    finally:
        httpd.shutdown()
        httpd.server_close()
        thread.join()


def test_urls_follow_the_official_layout(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("YCB_BASE_URL", raising=False)
    assert archive_url("025_mug") == (
        "http://ycb-benchmarks.s3-website-us-east-1.amazonaws.com/data/google/025_mug_google_16k.tgz"
    )
    assert archive_url("001_chips_can", "http://m/x") == (
        "http://m/x/berkeley/001_chips_can/001_chips_can_berkeley_meshes.tgz"
    )
    monkeypatch.setenv("YCB_BASE_URL", "http://mirror/")
    assert archive_url("025_mug") == "http://mirror/google/025_mug_google_16k.tgz"


def test_fetches_missing_objects_once(server: Server, tmp_path: Path, ycb_root: Path) -> None:
    ids = [*GOOGLE_IDS, "001_chips_can"]
    folders = ensure_objects(ids, tmp_path, server.base_url, progress=False)
    assert folders == [tmp_path / i for i in ids]
    for object_id in GOOGLE_IDS:
        got = tmp_path / object_id / "google_16k" / "textured.obj"
        assert (
            got.read_bytes() == (ycb_root / object_id / "google_16k" / "textured.obj").read_bytes()
        )
    assert (tmp_path / "001_chips_can" / "tsdf" / "nontextured.obj").is_file()
    assert (tmp_path / "001_chips_can" / "poisson" / "README").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(ids)  # no temp files left
    catalog = load_catalog(tmp_path)
    assert {s.id for s in catalog.objects} == {*ids, "drill_box"}

    served = len(server.requests)
    assert ensure_objects(ids, tmp_path, server.base_url, progress=False) == folders
    assert len(server.requests) == served


def test_missing_archive_names_url_and_offline_alternative(server: Server, tmp_path: Path) -> None:
    with pytest.raises(YcbDownloadError) as info:
        ensure_objects(["025_mug"], tmp_path, server.base_url, progress=False)
    message = str(info.value)
    assert f"{server.base_url}google/025_mug_google_16k.tgz" in message
    assert "404" in message and "YCB_ROOT" in message
    assert list(tmp_path.iterdir()) == []


def test_rejects_path_traversal(server: Server, tmp_path: Path) -> None:
    root = tmp_path / "ycb"
    with pytest.raises(YcbDownloadError, match="unsafe member"):
        ensure_objects(["003_cracker_box"], root, server.base_url, progress=False)
    assert not (tmp_path / "escaped.txt").exists()
    assert list(root.iterdir()) == []


def test_unknown_id(tmp_path: Path) -> None:
    with pytest.raises(UnknownObjectError, match="999_teapot"):
        ensure_objects(["999_teapot"], tmp_path, "http://127.0.0.1:9/", progress=False)


def test_bench_scene_on_a_fresh_machine_fetches_what_it_needs(
    server: Server, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The README's run path with an empty YCB folder: the object is downloaded, then used."""
    from benchmark.cli.main import main

    root = tmp_path / "ycb"
    monkeypatch.setenv("YCB_ROOT", str(root))
    monkeypatch.setenv("YCB_BASE_URL", server.base_url)
    out = tmp_path / "out"
    assert main(["scene", "--object", "jello", "--pose", "0", "--out", str(out)]) == 0
    assert (root / "009_gelatin_box" / "google_16k" / "textured.obj").is_file()
    assert (out / "object_cloud.ply").stat().st_size > 1000
