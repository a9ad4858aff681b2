"""/v1/infer with archives and bags: a TUM RGB-D folder, a rosbag2 folder, a rosbag1 file, a KIT take, a
detections/1 document with depth files."""

from __future__ import annotations

import io
import json
import tarfile
import zipfile

import pytest
from fastapi.testclient import TestClient

from perception.synthetic import RgbdScene
from service.app import create_app
from service.settings import Settings
from tests.conftest import copy_kb
from tests.perception.test_depth import _write
from tests.perception.test_kit import make_take
from tests.perception.test_rosbag import make_bag
from tests.perception.test_tum import make_tum


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    root = copy_kb(tmp_path_factory.mktemp("kb"))
    with TestClient(create_app(Settings(workers=1, kb_dir=root, max_upload_mb=4, cache_entries=0))) as c:
        yield c


def _zip(folder, prefix: str = "") -> bytes:
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as z:
        for path in sorted(folder.rglob("*")):
            if path.is_file():
                z.write(path, prefix + str(path.relative_to(folder)))
    return out.getvalue()


def _tar(folder) -> bytes:
    out = io.BytesIO()
    with tarfile.open(fileobj=out, mode="w:gz") as t:
        t.add(folder, arcname=folder.name)
    return out.getvalue()


def _sources(answer) -> set:
    return {r.get("source") for e in answer["chain"]["events"] for r in e["relations"]}


def test_a_kit_take_as_a_zip(client, tmp_path):
    body = _zip(make_take(tmp_path / "take"), "take/")
    r = client.post("/v1/infer?domain=tabletop", content=body, headers={"content-type": "application/zip"})
    assert r.status_code == 200, r.text
    assert _sources(r.json()) == {"box3d"}


def test_detections_with_depth_as_a_tar_gz_form_upload(client, tmp_path):
    (tmp_path / "doc").mkdir()
    _write(tmp_path / "doc", RgbdScene.tabletop(160, 120), frames=10)
    r = client.post("/v1/infer", files={"file": ("scene.tar.gz", _tar(tmp_path / "doc"), "application/gzip")})
    assert r.status_code == 200, r.text
    assert _sources(r.json()) == {"depth"}


def test_a_tum_folder_as_a_zip_with_a_colour_profile(client, tmp_path):
    body = _zip(make_tum(tmp_path / "rgbd", RgbdScene.tabletop(320, 240), frames=12))
    profile = {"cup": {"hsv": [[[0, 240, 200], [5, 255, 240]]], "max": 1},
               "hand": {"hsv": [[[100, 240, 200], [115, 255, 240]]], "max": 1}}
    r = client.post("/v1/infer?hands=false", files={"file": ("rgbd.zip", body, "application/zip"),
                                                    "profile": (None, json.dumps(profile))})
    assert r.status_code == 200, r.text
    assert _sources(r.json()) == {"depth"}


PROFILE = {"cup": {"hsv": [[[0, 240, 200], [5, 255, 240]]], "max": 1},
           "hand": {"hsv": [[[100, 240, 200], [115, 255, 240]]], "max": 1}}


@pytest.mark.parametrize("ros1", [True, False])
def test_a_ros_bag_as_a_file_or_a_zipped_rosbag2_folder(client, tmp_path, ros1):
    scene = RgbdScene.tabletop(320, 240)
    if ros1:
        upload = ("take.bag", make_bag(tmp_path / "take.bag", scene, ros1=True, frames=8).read_bytes(),
                  "application/octet-stream")
    else:
        upload = ("take.zip", _zip(make_bag(tmp_path / "take", scene, frames=8), "take/"), "application/zip")
    r = client.post("/v1/infer?hands=false", files={"file": upload, "profile": (None, json.dumps(PROFILE))})
    assert r.status_code == 200, r.text
    assert _sources(r.json()) == {"depth"}


def test_a_broken_bag_upload_is_named(client):
    r = client.post("/v1/infer?hands=false", files={"file": ("take.bag", b"#ROSBAG V2.0\nbroken", "application/x-bag")})
    assert r.status_code == 422, r.text
    assert "not a readable ROS bag" in r.text


def _member_zip(name: str, data: bytes = b"x") -> bytes:
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w", compression=zipfile.ZIP_DEFLATED) as z:
        z.writestr(name, data)
    return out.getvalue()


@pytest.mark.parametrize(("body", "fragment"), [
    (_member_zip("../evil.json"), "leaves the archive's folder"),
    (_member_zip("/abs.json"), "absolute"),
    (_member_zip("a.txt"), "one detections/1 JSON"),
    (b"not a zip at all", "not a readable archive"),
    (_member_zip("big.bin", b"\0" * 5_000_000), "expands past the upload limit"),
])
def test_bad_archives_are_422(client, body, fragment):
    r = client.post("/v1/infer", content=body, headers={"content-type": "application/zip"})
    assert r.status_code == 422 and fragment in r.text, r.text


def test_a_json_body_naming_depth_files_is_refused(client, tmp_path):
    (tmp_path / "doc").mkdir()
    doc = _write(tmp_path / "doc", RgbdScene.tabletop(160, 120), frames=3)
    r = client.post("/v1/infer", content=json.dumps(doc), headers={"content-type": "application/json"})
    assert r.status_code == 422 and "document's folder" in r.text, r.text
