"""The retargeting job end to end: dataset contents, determinism across workers and backends,
resuming after kill -9, bad clips, and the exported dataset in LeRobot's own tools."""

from __future__ import annotations

import http.server
import json
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import replace
from pathlib import Path
from typing import ClassVar

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from gl_helpers import requires_gl
from retarget_motion import motion_clip, robot_motion

from lerobot_hop.datasets.export import ATTEMPTS_FILE, load_provenance
from lerobot_hop.features import ACTION, POINTCLOUD, STATE
from lerobot_hop.retarget.attempt import PruneConfig, RetargetConfig
from lerobot_hop.retarget.clips import ClipsConfig
from lerobot_hop.retarget.results import load_result
from lerobot_hop.retarget.run import EXIT_NOTHING, EXIT_OK, EXIT_PARTIAL, RetargetJobConfig, run

REPO_ID = "local/hop_retarget_test"
JOB_ARGS = ["--clips.num=3", "--attempts=3", "--chunk_size=1", "--seed=0", f"--repo_id={REPO_ID}"]


def job(output_dir: Path, **overrides) -> RetargetJobConfig:
    config = RetargetJobConfig(
        clips=ClipsConfig(num=3), attempts=3, chunk_size=1, seed=0, repo_id=REPO_ID, workers=2
    )
    return replace(config, output_dir=str(output_dir), **overrides)


def dataset_table(root: Path) -> dict[str, np.ndarray]:
    """Every frame of the dataset's parquet files, column by column, in file order."""
    tables = [pq.read_table(p) for p in sorted((root / "data").rglob("*.parquet"))]
    columns = (STATE, ACTION, POINTCLOUD, "episode_index", "frame_index", "task_index")
    return {c: np.concatenate([np.array(t.column(c).to_pylist()) for t in tables]) for c in columns}


def assert_same_dataset(a: Path, b: Path) -> None:
    ta, tb = dataset_table(a), dataset_table(b)
    assert len(ta[STATE]) == len(tb[STATE]) > 0
    for column, values in ta.items():
        np.testing.assert_array_equal(values, tb[column])
    pd.testing.assert_frame_equal(load_provenance(a), load_provenance(b))
    assert (a / "meta/stats.json").read_text() == (b / "meta/stats.json").read_text()


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("reference")
    assert run(job(out)) == EXIT_OK
    return out


def test_job_writes_a_loadable_dataset_with_provenance(reference):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    summary = json.loads((reference / "summary.json").read_text())
    assert summary["status"] == "success" and summary["attempts"] == 9
    assert summary["kept"] == summary["episodes"] > 0
    assert summary["kept_tracking_error_m"]["median"] < 0.01
    assert summary["kept_tracking_error_m"]["p95"] < 0.02
    assert (reference / "tracking_error_hist.png").stat().st_size > 0
    assert (reference / "keep_rate_per_clip.png").stat().st_size > 0

    root = reference / "dataset"
    window = [i / 20 for i in range(-15, 1)]
    ds = LeRobotDataset(
        REPO_ID, root=root, delta_timestamps={STATE: window, POINTCLOUD: window, ACTION: [0.0]}
    )
    provenance = load_provenance(root)
    assert ds.num_episodes == len(provenance) == summary["kept"]
    item = ds[len(ds) - 1]
    assert item[STATE].shape == (16, 23) and item[POINTCLOUD].shape == (16, 100, 3)
    assert item["task"] == f"manipulate the {provenance['source_object_name'].iloc[-1]}"
    assert ds.meta.robot_type == "xarm7_allegro_right" and ds.fps == 20
    assert "Retargeted by lerobot-hop" in (root / "README.md").read_text()
    attempts = pd.read_parquet(root / ATTEMPTS_FILE)
    assert len(attempts) == 9 and attempts["kept"].sum() == summary["kept"]

    # Episode 0 is the first kept attempt: frame j = (state φ[j], action sent at step j + 1).
    first = provenance.iloc[0]
    results = sorted((reference / "work/results").glob(f"clip{first.clip_index:06d}_att{first.attempt:06d}*"))
    result = load_result(results[0])
    attempt = dict(result.kept)[int(first.attempt)]
    table = dataset_table(root)
    episode = table["episode_index"] == 0
    assert episode.sum() == len(attempt.states) - 1
    np.testing.assert_allclose(table[STATE][episode], attempt.states[:-1], atol=1e-6)
    np.testing.assert_allclose(table[ACTION][episode], attempt.actions[1:], atol=1e-6)
    np.testing.assert_allclose(table[POINTCLOUD][episode], attempt.pointclouds[:-1], atol=1e-6)
    assert first.attempt_seed == attempt.metrics["seed"]


def test_same_seed_gives_the_same_dataset_whatever_the_worker_count(reference, tmp_path):
    assert run(job(tmp_path, workers=1)) == EXIT_OK
    assert_same_dataset(reference / "dataset", tmp_path / "dataset")


def test_ray_backend_gives_the_same_dataset(reference, tmp_path):
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        assert run(job(tmp_path, backend="ray")) == EXIT_OK
    finally:
        ray.shutdown()
    assert_same_dataset(reference / "dataset", tmp_path / "dataset")


def test_resumes_after_kill_9_without_lost_or_duplicated_episodes(reference, tmp_path):
    command = [sys.executable, "-m", "lerobot_hop.retarget.run", *JOB_ARGS, f"--output_dir={tmp_path}"]
    process = subprocess.Popen(
        command, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    results = tmp_path / "work" / "results"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not list(results.glob("clip*.npz")) and process.poll() is None:
        time.sleep(0.05)
    os.killpg(process.pid, signal.SIGKILL)  # the driver and its workers, mid-job
    process.wait()
    finished = {p.name: p.stat().st_mtime_ns for p in results.glob("clip*.npz")}
    assert 0 < len(finished) < 9, "the kill must land mid-job"
    assert not (tmp_path / "dataset").exists()

    assert run(job(tmp_path)) == EXIT_OK
    for name, mtime in finished.items():  # finished chunks were reused, not recomputed
        assert (results / name).stat().st_mtime_ns == mtime
    assert len(list(results.glob("clip*.npz"))) == 9
    assert_same_dataset(reference / "dataset", tmp_path / "dataset")


def test_rerun_with_another_config_is_refused(reference):
    with pytest.raises(SystemExit, match="different job"):
        run(job(reference, seed=1))


def test_bad_clips_are_reported_and_skipped(tmp_path):
    clips = tmp_path / "clips"
    motion_clip(robot_motion(40)).save(clips / "a_good.npz")
    (clips / "b_corrupt.npz").write_bytes(b"not a zip file")
    far = motion_clip(robot_motion(40))
    far.object_pose[:, 0, 3] += 1.0  # the hand never comes near the object: ClipError
    far.save(clips / "c_far.npz")
    config = job(tmp_path / "out", clips=ClipsConfig(source="clips", path=str(clips)), attempts=2)
    assert run(config) == EXIT_PARTIAL
    summary = json.loads((tmp_path / "out/summary.json").read_text())
    assert summary["status"] == "partial"
    assert [c["clip_index"] for c in summary["clips_failed"]] == [1, 2]
    assert "ClipError" in summary["clips_failed"][1]["error"]
    assert summary["clips_retargeted"] == 1 and summary["kept"] == 2
    assert set(load_provenance(tmp_path / "out/dataset")["clip_index"]) == {0}


def test_nothing_kept_exits_with_failure(tmp_path):
    strict = RetargetConfig(prune=PruneConfig(max_error=0.001))
    assert run(job(tmp_path, clips=ClipsConfig(num=1), attempts=1, retarget=strict)) == EXIT_NOTHING
    assert json.loads((tmp_path / "summary.json").read_text())["status"] == "failed"
    assert not (tmp_path / "dataset").exists()


def test_lerobot_train_runs_on_the_dataset(reference, tmp_path):
    command = [
        str(Path(sys.executable).with_name("lerobot-train")),
        f"--dataset.repo_id={REPO_ID}",
        f"--dataset.root={reference / 'dataset'}",
        "--policy.type=hop",
        "--policy.device=cpu",
        "--policy.push_to_hub=false",
        "--steps=2",
        "--batch_size=4",
        "--num_workers=0",
        "--save_checkpoint=false",
        "--log_freq=1",
        f"--output_dir={tmp_path / 'train'}",
    ]
    result = subprocess.run(command, capture_output=True, text=True, timeout=240)
    assert result.returncode == 0, result.stderr[-3000:]
    assert "step:2" in result.stdout + result.stderr


def test_lerobot_dataset_viz_opens_the_dataset(reference, tmp_path):
    command = [
        str(Path(sys.executable).with_name("lerobot-dataset-viz")),
        f"--repo-id={REPO_ID}",
        f"--root={reference / 'dataset'}",
        "--episode-index=0",
        "--save=1",
        f"--output-dir={tmp_path}",
        "--num-workers=0",
    ]
    result = subprocess.run(command, capture_output=True, text=True, timeout=240)
    assert result.returncode == 0, result.stderr[-3000:]
    (recording,) = tmp_path.glob("*.rrd")
    assert recording.stat().st_size > 10_000


class _HubMirror(http.server.BaseHTTPRequestHandler):
    """Records requests and refuses them: enough to see where an upload would go, and how."""

    requests: ClassVar[list] = []

    def do_POST(self):
        body = self.rfile.read(int(self.headers.get("Content-Length", 0)))
        _HubMirror.requests.append((self.path, json.loads(body or b"{}")))
        self.send_response(403)
        self.send_header("Content-Type", "application/json")
        self.end_headers()
        self.wfile.write(b'{"error": "test mirror refuses uploads"}')

    def log_message(self, *args):
        pass


def test_push_to_hub_goes_to_hf_endpoint_as_private(reference):
    server = http.server.HTTPServer(("127.0.0.1", 0), _HubMirror)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    env = {
        **os.environ,
        "HF_ENDPOINT": f"http://127.0.0.1:{server.server_port}",
        "HF_HUB_OFFLINE": "0",
        "HF_TOKEN": "hf_test_token_not_real",
    }
    code = (
        "from lerobot_hop.datasets.export import push_dataset; "
        f"push_dataset({str(reference / 'dataset')!r}, 'someone/hop_test', private=True)"
    )
    try:
        command = [sys.executable, "-c", code]
        result = subprocess.run(command, env=env, capture_output=True, text=True, timeout=120)
    finally:
        server.shutdown()
    assert result.returncode != 0  # the mirror refused: nothing was uploaded anywhere
    path, body = _HubMirror.requests[0]
    assert path == "/api/repos/create"
    assert body["name"] == "hop_test" and body["organization"] == "someone"
    assert body["type"] == "dataset" and body["visibility"] == "private"


def test_episodes_per_clip_can_be_capped(tmp_path):
    motion_clip(robot_motion(30)).save(tmp_path / "clips/a.npz")
    clips = ClipsConfig(source="clips", path=str(tmp_path / "clips"))
    assert run(job(tmp_path / "out", clips=clips, attempts=2, max_episodes_per_clip=1)) == EXIT_OK
    summary = json.loads((tmp_path / "out/summary.json").read_text())
    assert summary["kept"] == 2 and summary["episodes"] == 1
    assert load_provenance(tmp_path / "out/dataset")["attempt"].tolist() == [0]


@requires_gl
def test_render_replays_an_episode_at_its_table(reference, tmp_path):
    import av

    from lerobot_hop.retarget.render import episode_arrays, open_dataset, render_episode
    from lerobot_hop.retarget.render import main as render_main
    from lerobot_hop.robot import SceneConfig

    dataset = reference / "dataset"
    render_main([f"--dataset_root={dataset}", "--episodes=[0]", "--frames=3", f"--output_dir={tmp_path}"])
    with av.open(str(tmp_path / "episode_000000.mp4")) as video:
        frames = np.stack([frame.to_ndarray(format="rgb24") for frame in video.decode(video=0)]).astype(int)
    table = dataset_table(dataset)
    assert len(frames) == int((table["episode_index"] == 0).sum())
    # the robot is drawn at the recorded states, and the object points on top
    states, points = episode_arrays(open_dataset(dataset), 0)
    no_points = np.zeros((2, 0, 3))
    start, end = render_episode(states[[0, -1]], no_points, SceneConfig())
    assert np.abs(start.astype(int) - end.astype(int)).mean() > 0.5
    (with_points,) = render_episode(states[:1], points[:1], SceneConfig())
    assert np.abs(with_points.astype(int) - start.astype(int)).max() > 100
    assert (tmp_path / "episodes.png").stat().st_size > 10_000
