"""POST /v1/infer's additions for the inspector, through the real app: ``detections=true`` (what
perception saw, with track ids) and ``Accept: application/x-ndjson`` (progress while a video is
perceived). Plain clients get what they got before."""

from __future__ import annotations

import json

import pytest
from fastapi.testclient import TestClient

from service.app import create_app
from service.progress import NDJSON
from service.settings import Settings
from tests.conftest import copy_kb
from tests.service.test_cli import CARTOON_PROFILE


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    with TestClient(create_app(Settings(workers=1, kb_dir=copy_kb(tmp_path_factory.mktemp("kb"))))) as c:
        yield c


@pytest.fixture(scope="module")
def video(tmp_path_factory):
    from perception.scenes import Scene
    from perception.video import write_video
    scene = Scene(320, 240, fps=15)
    return write_video(tmp_path_factory.mktemp("video") / "scene.avi",
                       (scene.render(i / scene.fps) for i in range(scene.frame_count)), scene.fps)


def upload(client, video, query: str, **headers: str):
    with video.open("rb") as f:
        return client.post(f"/v1/infer?horizon=1&hands=false{query}", headers=headers,
                           files={"file": ("scene.avi", f, "video/x-msvideo")},
                           data={"profile": json.dumps(CARTOON_PROFILE)})


def lines(response) -> list[dict]:
    return [json.loads(line) for line in response.text.splitlines()]


def test_detections_are_added_only_where_asked(client):
    from perception.formats import write_detections_json
    from perception.scenes import Scene
    document = write_detections_json(Scene().recording())
    for frame in document["frames"]:  # the tracker names them
        for d in frame["detections"]:
            d.pop("track", None)
    plain = client.post("/v1/infer?horizon=1", json=document).json()
    assert "detections" not in plain
    answer = client.post("/v1/infer?horizon=1&detections=true", json=document).json()
    seen = answer["detections"]
    assert seen["format"] == "detections/1" and (seen["width"], seen["height"]) == (document["width"],
                                                                                    document["height"])
    assert [f["frame"] for f in seen["frames"]] == [f["frame"] for f in document["frames"]]
    tracks = {d["track"] for f in seen["frames"] for d in f["detections"]}
    assert {o["id"] for o in answer["chain"]["objects"]} <= tracks
    assert all("mask" not in d for f in seen["frames"] for d in f["detections"])
    assert {k: v for k, v in answer.items() if k != "detections"} == plain


def test_a_video_streams_its_progress_then_the_answer(client, video):
    plain = upload(client, video, "&fps=5")
    assert plain.headers["content-type"] == "application/json" and "detections" not in plain.json()
    streamed = upload(client, video, "&fps=5&detections=true", accept=NDJSON)
    assert streamed.status_code == 200 and streamed.headers["content-type"].startswith(NDJSON)
    got = lines(streamed)
    progress = [line["progress"] for line in got[:-1]]
    assert progress and all(p["frames_total"] == progress[0]["frames_total"] for p in progress)
    done = [p["frames_done"] for p in progress]
    assert done == sorted(done) and progress[-1] == {"phase": "deciding", "frames_done": done[-1],
                                                     "frames_total": done[-1]}
    result = got[-1]["result"]
    assert got[-1]["kb_version"] == plain.headers["x-kb-version"]
    assert {k: v for k, v in result.items() if k != "detections"} == plain.json()
    # sampled at 5 of the video's 15 frames a second: the frames keep the video's numbers, and the
    # document's fps places them (frame / fps is the time in the video, as the chain's events say)
    seen = result["detections"]
    assert [f["frame"] for f in seen["frames"]][:3] == [0, 3, 6] and seen["fps"] == pytest.approx(15)
    frames = {f["frame"] for f in seen["frames"]}
    for event in result["chain"]["events"]:
        assert event["frame"] in frames and event["time"] == pytest.approx(event["frame"] / seen["fps"], abs=1e-3)


def test_a_streamed_error_reads_like_the_plain_one(client):
    files = {"file": ("broken.mp4", b"\0garbage" * 100, "video/mp4")}
    plain = client.post("/v1/infer", files=files)
    streamed = client.post("/v1/infer", files=files, headers={"accept": NDJSON})
    assert plain.status_code == 422 and streamed.status_code == 200
    error = lines(streamed)[-1]["error"]
    assert error["status"] == 422 and error["detail"] == plain.json()["detail"]
    assert error["detail"][0]["loc"] == "file" and error["request_id"] == streamed.headers["x-request-id"]
