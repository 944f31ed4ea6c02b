"""hop-convert: every healthy sequence converted, every bad one reported, exit codes."""

import json
import tempfile
from pathlib import Path

import numpy as np
import pytest
from dataset_helpers import hand_trajectory, object_trajectory
from dataset_layouts import CORRUPTIONS, corrupt, write_dexycb, write_ho3d, write_pipeline_npz
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from lerobot_hop.datasets import HandObjectClip
from lerobot_hop.datasets import convert as hop_convert


def convert(source: str, root: Path, out: Path, *flags: str) -> tuple[int, dict]:
    code = hop_convert.main([f"--source={source}", f"--root={root}", f"--out={out}", *flags])
    return code, json.loads((out / hop_convert.REPORT_NAME).read_text())


def test_dexycb_healthy_sequences_converted_bad_ones_reported(tmp_path, capsys):
    root, out = tmp_path / "dexycb", tmp_path / "out"
    write_dexycb(root, "s1/left", side="left", hidden=(0, 1, 15, 29))
    write_dexycb(root, "s2/truncated")
    corrupt(root / "s2/truncated/836212060125/labels_000005.npz", "truncated")
    write_dexycb(root, "s3/mm", scale=1000.0)
    write_dexycb(root, "s4/ok")
    code, report = convert("dexycb", root, out)
    assert code == hop_convert.EXIT_PARTIAL == 2
    assert sorted(p.name for p in out.glob("*.npz")) == ["s1__left.npz", "s4__ok.npz"]
    clip = HandObjectClip.load(out / "s1__left.npz")
    assert clip.side == "left" and clip.num_frames == 27  # saved as observed; prepare() mirrors
    np.testing.assert_array_equal(np.flatnonzero(~clip.hand_observed) + 2, [15])
    failed = {e["sequence"]: e["reason"] for e in report["failed"]}
    assert sorted(failed) == ["s2/truncated", "s3/mm"]
    assert "labels_000005.npz: not an .npz (zip) archive" in failed["s2/truncated"]
    assert "millimetres" in failed["s3/mm"]
    (entry,) = [e for e in report["converted"] if e["sequence"] == "s1/left"]
    assert entry["files"][0]["interpolated_fraction"] == pytest.approx(1 / 27, abs=1e-4)
    text = capsys.readouterr().out
    assert "wrote 2 clips from 2/4 sequences" in text and "failed (2):\n  s2/truncated: " in text


def long_gap_npz(path: Path) -> None:
    """90 frames (3 s) of a still hand over a spinning object; no hand in frames 10-11 and 40-49."""
    valid = np.ones(90, dtype=bool)
    valid[[10, 11, *range(40, 50)]] = False
    write_pipeline_npz(
        path,
        keypoints=hand_trajectory(90, start=(0.5, 0.0, 0.12), velocity=(0.0, 0.0, 0.0)),
        object_pose=object_trajectory(90, start=(0.55, 0.0, 0.05)),
        valid=valid,
    )


def test_long_gap_splits_the_sequence_or_rejects_it(tmp_path):
    long_gap_npz(tmp_path / "video.npz")
    code, report = convert("npz", tmp_path / "video.npz", tmp_path / "split")
    assert code == 0
    files = report["converted"][0]["files"]
    assert [Path(f["path"]).name for f in files] == ["video__part1.npz", "video__part2.npz"]
    assert [f["frames"] for f in files] == [40, 40]
    assert [f["interpolated_fraction"] for f in files] == [0.05, 0.0]  # frames 10-11 of part 1
    part = HandObjectClip.load(files[1]["path"])
    assert part.clip_id == "pipeline/video/part2" and part.timestamps[0] == pytest.approx(50 / 30)

    code, report = convert("npz", tmp_path / "video.npz", tmp_path / "reject", "--long_gaps=reject")
    assert code == hop_convert.EXIT_NOTHING == 1 and not list((tmp_path / "reject").glob("*.npz"))
    assert "hand unobserved for 0.37 s at clip frames 40-49" in report["failed"][0]["reason"]
    code, _ = convert("npz", tmp_path / "video.npz", tmp_path / "wide", "--max_gap=0.4")
    assert code == 0 and [p.name for p in (tmp_path / "wide").glob("*.npz")] == ["video.npz"]


def test_ho3d_world_from_camera_file_sets_the_world(tmp_path):
    hand, _ = write_ho3d(tmp_path / "ho3d")
    world = np.eye(4)
    world[:3, :3] = Rotation.from_euler("xz", [25, 40], degrees=True).as_matrix()
    np.savetxt(tmp_path / "camera.txt", world)
    camera = f"--world_from_camera={tmp_path / 'camera.txt'}"
    code, _ = convert("ho3d", tmp_path / "ho3d", tmp_path / "out", camera)
    assert code == 0
    clip = HandObjectClip.load(tmp_path / "out" / "MC1.npz")
    # placing on the table only translates: displacements are the camera's, rotated into the world
    np.testing.assert_allclose(
        clip.keypoints - clip.keypoints[0], (hand - hand[0]) @ world[:3, :3].T, atol=1e-5
    )
    assert "world_from_camera given" in clip.source.notes

    np.savetxt(tmp_path / "bad.txt", np.diag([1.0, 2.0, 1.0, 1.0]))
    flags = [f"--root={tmp_path / 'ho3d'}", f"--out={tmp_path / 'x'}"]
    flags.append(f"--world_from_camera={tmp_path / 'bad.txt'}")
    assert hop_convert.main(["--source=ho3d", *flags]) == hop_convert.EXIT_NOTHING
    assert not (tmp_path / "x").exists()


BAD_FILES = {
    **{kind: lambda path, kind=kind: (write_pipeline_npz(path), corrupt(path, kind)) for kind in CORRUPTIONS},
    "mm_labelled_m": lambda path: write_pipeline_npz(
        path, keypoints=hand_trajectory(30, start=(0.5, 0.0, 0.12)) * 1000
    ),
    "wrong_shape": lambda path: write_pipeline_npz(path, keypoints=np.zeros((30, 20, 3))),
    "no_keypoints": lambda path: np.savez(path, object_points=np.zeros((5, 3))),
}


@settings(max_examples=12, deadline=None)
@given(kinds=st.lists(st.sampled_from(["healthy", *BAD_FILES]), min_size=1, max_size=6))
def test_any_mix_of_files_converts_every_healthy_one_and_reports_every_bad_one(kinds):
    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "in").mkdir()
        paths = [Path(tmp) / "in" / f"{i:02d}_{kind}.npz" for i, kind in enumerate(kinds)]
        for path, kind in zip(paths, kinds, strict=True):
            (write_pipeline_npz if kind == "healthy" else BAD_FILES[kind])(path)
        code, report = convert("npz", Path(tmp) / "in", Path(tmp) / "out")
        healthy = {p.stem for p, k in zip(paths, kinds, strict=True) if k == "healthy"}
        bad = {p.stem for p in paths} - healthy
        assert {p.stem for p in (Path(tmp) / "out").glob("*.npz")} == healthy
        assert {e["sequence"] for e in report["failed"]} == bad
        for entry in report["failed"]:
            assert entry["error"] == "ClipError" and f"{entry['sequence']}.npz: " in entry["reason"]
        assert code == (0 if not bad else 2 if healthy else 1) == report["exit_code"]
