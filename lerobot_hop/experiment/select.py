"""Pick a BC run's checkpoint to test from its validation evaluations, by one rule for every arm.

    python -m lerobot_hop.experiment.select --validation_dir=RUN/val \\
        --checkpoints_dir=RUN/train/checkpoints --output_dir=RUN/selected [--keep_steps=[9000]]

The rule, fixed before any run: the highest validation success rate; ties go to the higher mean
max reward, then to the earlier step. Validation episodes use their own seeds (never the test
seeds), so the tested score is not the one the choice was made on. Writes `selection.json` and links
`pretrained_model` to the chosen checkpoint; `prune` then deletes what no test reads (every
`training_state`, and the weights of checkpoints other than the chosen, the last and `keep_steps`).
"""

from __future__ import annotations

import json
import os
import shutil
import sys
from dataclasses import dataclass, field
from pathlib import Path

import draccus


@dataclass(frozen=True)
class Score:
    step: int
    success_rate: float
    avg_max_reward: float
    n_episodes: int


@dataclass
class SelectConfig:
    validation_dir: Path  # one lerobot-eval output per checkpoint, named by its 6-digit step
    checkpoints_dir: Path  # lerobot-train's checkpoints/
    output_dir: Path
    keep_steps: list[int] = field(default_factory=list)  # checkpoints other tests read
    prune: bool = True


def read_scores(validation_dir: Path) -> list[Score]:
    """The validation score of every checkpoint, from lerobot-eval's eval_info.json."""
    scores = []
    for info_path in sorted(validation_dir.glob("*/eval_info.json")):
        overall = json.loads(info_path.read_text())["overall"]
        step = int(info_path.parent.name)
        rate, reward = overall["pc_success"] / 100, overall["avg_max_reward"]
        scores.append(Score(step, rate, reward, overall["n_episodes"]))
    if not scores:
        raise FileNotFoundError(f"no */eval_info.json under {validation_dir}: nothing to select from")
    return scores


def best(scores: list[Score]) -> Score:
    """Highest success, then highest mean max reward, then the earliest step."""
    return max(scores, key=lambda s: (s.success_rate, s.avg_max_reward, -s.step))


def prune(checkpoints_dir: Path, keep: set[int]) -> None:
    for folder in sorted(p for p in checkpoints_dir.iterdir() if p.name.isdigit()):
        shutil.rmtree(folder / "training_state", ignore_errors=True)
        if int(folder.name) not in keep:
            shutil.rmtree(folder)


def select(cfg: SelectConfig) -> Score:
    scores = read_scores(cfg.validation_dir)
    chosen = best(scores)
    model = cfg.checkpoints_dir / f"{chosen.step:06d}" / "pretrained_model"
    if not model.is_dir():
        raise FileNotFoundError(f"the selected checkpoint {model} does not exist")
    cfg.output_dir.mkdir(parents=True, exist_ok=True)
    link = cfg.output_dir / "pretrained_model"
    link.unlink(missing_ok=True)
    link.symlink_to(os.path.relpath(model, cfg.output_dir))  # relative: the output folder may move
    record = {"rule": best.__doc__, "selected_step": chosen.step, "scores": [vars(s) for s in scores]}
    (cfg.output_dir / "selection.json").write_text(json.dumps(record, indent=2))
    if cfg.prune:
        last = max(s.step for s in scores)
        prune(cfg.checkpoints_dir, {chosen.step, last, *cfg.keep_steps})
    return chosen


def main(argv: list[str] | None = None) -> int:
    cfg = draccus.parse(SelectConfig, args=sys.argv[1:] if argv is None else argv)
    chosen = select(cfg)
    print(f"selected step {chosen.step}: validation success {chosen.success_rate:.0%} of {chosen.n_episodes}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
