"""`hop` pretraining under LeRobot's own distributed training (LeRobot >= 0.7: accelerate DDP).

Two CPU processes (gloo) launched by torchrun through lerobot-train itself: both ranks step (DDP
all-reduces every backward, and the log counts both ranks' samples), the checkpoint finetunes with
`--policy.path`, and the loss lands where single-process runs of the same effective batch land.
"""

import re
import sys
from importlib.util import find_spec
from pathlib import Path

import pytest
from hop_helpers import run_lerobot_train

pytestmark = pytest.mark.skipif(
    find_spec("lerobot.distributed") is None, reason="this LeRobot has no lerobot.distributed (< 0.7)"
)
TORCHRUN = str(Path(sys.executable).with_name("torchrun"))
STEPS, PER_RANK_BATCH, RANKS = 30, 4, 2


def train_args(root: Path, seed: int, batch_size: int) -> list[str]:
    return [
        "--policy.type=hop",
        "--dataset.repo_id=local/hop_tiny",
        f"--dataset.root={root}",
        f"--batch_size={batch_size}",
        f"--steps={STEPS}",
        f"--save_freq={STEPS}",
        f"--seed={seed}",
        "--trackio.enable=false",
    ]


def logged(log: str, step: int) -> dict[str, float]:
    """The `step:N ... loss:x ...` line lerobot-train logs at `step`, as numbers."""
    line = next(line for line in log.splitlines() if f"step:{step} " in line and "loss:" in line)
    return {key: float(value.rstrip("KM")) for key, value in re.findall(r"(\w+):([\d.]+[KM]?)\b", line)}


@pytest.fixture(scope="module")
def ddp_run(tiny_dataset_root, tmp_path_factory) -> tuple[str, Path]:
    output_dir = tmp_path_factory.mktemp("hop_ddp") / "run"
    result = run_lerobot_train(
        train_args(tiny_dataset_root, seed=0, batch_size=PER_RANK_BATCH),
        output_dir,
        timeout=300,
        launcher=(TORCHRUN, "--standalone", f"--nproc_per_node={RANKS}"),
    )
    return result.stdout + result.stderr, output_dir


def test_both_ranks_train_one_model(ddp_run):
    log, output_dir = ddp_run
    assert f"Effective batch size: {PER_RANK_BATCH} x {RANKS} dp workers" in log
    assert logged(log, STEPS)["smpl"] == STEPS * PER_RANK_BATCH * RANKS  # every step counts both ranks
    assert (output_dir / "checkpoints" / "last" / "pretrained_model" / "model.safetensors").exists()


def test_the_checkpoint_finetunes_with_policy_path(ddp_run, tiny_dataset_root, tmp_path):
    _, output_dir = ddp_run
    pretrained = output_dir / "checkpoints" / "last" / "pretrained_model"
    result = run_lerobot_train(
        [
            f"--policy.path={pretrained}",
            "--dataset.repo_id=local/hop_tiny",
            f"--dataset.root={tiny_dataset_root}",
            "--batch_size=4",
            "--steps=10",
            "--save_freq=10",
            "--trackio.enable=false",
        ],
        tmp_path / "bc",
    )
    assert logged(result.stdout + result.stderr, 10)["loss"] > 0


def test_loss_matches_single_process_runs_within_seed_noise(ddp_run, tiny_dataset_root, tmp_path):
    """Seeds 0 and 1 in one process at the same effective batch bound the seed noise."""
    ddp_loss = logged(ddp_run[0], STEPS)["loss"]
    single = [
        logged(
            (lambda r: r.stdout + r.stderr)(
                run_lerobot_train(
                    train_args(tiny_dataset_root, seed, PER_RANK_BATCH * RANKS), tmp_path / f"single_{seed}"
                )
            ),
            STEPS,
        )["loss"]
        for seed in (0, 1)
    ]
    first = logged(ddp_run[0], 10)["loss"]
    assert ddp_loss < first  # it learns
    noise = abs(single[0] - single[1])
    assert abs(ddp_loss - sum(single) / 2) <= 2 * noise + 0.05 * ddp_loss, (ddp_loss, single)
