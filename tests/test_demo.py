"""make demo's stage runner: finished stages are skipped, interrupted ones rerun from a clean slate."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from lerobot_hop.demo import STAGES, Stage, run_stage

# like lerobot-train: refuses an existing output directory, then writes its output
WRITE = "import pathlib, sys; out = pathlib.Path(sys.argv[1]); out.mkdir(); (out / 'done').write_text('ok')"


def stage(leftovers: bool) -> Stage:
    return Stage(
        "train",
        lambda out: out / "run" / "done",
        lambda out: [sys.executable, "-c", WRITE, str(out / "run")],
        (lambda out: out / "run") if leftovers else None,
    )


def test_an_interrupted_stage_is_cleared_and_rerun(tmp_path):
    (tmp_path / "run").mkdir()  # what a killed run left
    (tmp_path / "run" / "partial").write_text("")
    run_stage(stage(leftovers=True), tmp_path)
    assert (tmp_path / "run" / "done").read_text() == "ok"
    assert not (tmp_path / "run" / "partial").exists()


def test_without_leftovers_a_failing_command_stops_the_demo(tmp_path):
    (tmp_path / "run").mkdir()
    with pytest.raises(SystemExit, match="demo stage 'train' failed"):
        run_stage(stage(leftovers=False), tmp_path)


def test_a_finished_stage_is_skipped(tmp_path):
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "done").write_text("earlier")
    run_stage(stage(leftovers=True), tmp_path)
    assert (tmp_path / "run" / "done").read_text() == "earlier"


def test_stages_that_cannot_resume_name_their_leftovers(tmp_path: Path):
    # the training and eval commands refuse or mix with a half-written output directory
    by_name = {s.name: s for s in STAGES}
    for name in ("pretrain", "finetune", "evaluate"):
        assert by_name[name].leftovers is not None
        assert by_name[name].done(tmp_path).is_relative_to(by_name[name].leftovers(tmp_path))
