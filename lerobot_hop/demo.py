"""`make demo`: HOP end to end on the embedded synthetic clips (no downloads, ~5 min on 2 cores).

    1. retarget   human clips -> robot trajectories -> LeRobotDataset  (hop-retarget)
    2. pretrain   the `hop` prior on that dataset                      (lerobot-train)
    3. demos      scripted-expert demos of grasp & lift                (envs.record)
    4. finetune   BC from the prior on the demos                       (lerobot-train --policy.path)
    5. evaluate   the finetuned policy closed loop in MuJoCo           (lerobot-eval)

Each stage is the command a user would run (printed before it runs), at a demo scale: a few
hundred training steps show the chain works, not a trained policy (the paper pretrains on ~70k
trajectories). A stage whose output already exists is skipped, so an interrupted demo resumes.
`--stages retarget,pretrain` runs a subset; `--out DIR` moves everything.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import shutil
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from rich.console import Console

console = Console()
BIN = Path(sys.executable).parent
TASK = "hop_grasp_lift"
TRAIN_STEPS = 300  # per training stage: enough to see the loss fall, far from a trained policy


@dataclass(frozen=True)
class Stage:
    name: str
    done: Callable[[Path], Path]  # the output whose existence means the stage is complete
    command: Callable[[Path], list[str]]
    # what an interrupted run of a command that cannot resume leaves behind: removed before a rerun
    leftovers: Callable[[Path], Path] | None = None


def _retarget(out: Path) -> list[str]:
    return [
        sys.executable, "-m", "lerobot_hop.retarget.run",
        "--clips.source=synthetic", "--clips.num=16", "--attempts=4", "--chunk_size=2",
        f"--output_dir={out / 'retarget'}", "--repo_id=local/hop_demo",
    ]  # fmt: skip


def _train(out: Path, run: str, dataset_root: Path, repo_id: str, init: list[str]) -> list[str]:
    return [
        sys.executable, "-m", "lerobot_hop.policies.hop.train", *init,
        f"--dataset.repo_id={repo_id}", f"--dataset.root={dataset_root}",
        "--policy.device=cpu", "--policy.push_to_hub=false", "--batch_size=32", f"--steps={TRAIN_STEPS}",
        f"--save_freq={TRAIN_STEPS}", "--log_freq=50", "--num_workers=0", f"--output_dir={out / run}",
    ]  # fmt: skip


def _checkpoint(out: Path, run: str) -> Path:
    return out / run / "checkpoints" / "last" / "pretrained_model"


def _pretrain(out: Path) -> list[str]:
    dataset = out / "retarget" / "dataset"
    return _train(out, "hop_prior", dataset, "local/hop_demo", ["--policy.type=hop"])


def _demos(out: Path) -> list[str]:
    return [
        sys.executable, "-m", "lerobot_hop.envs.record", f"--env-type={TASK}", "--num-demos=10",
        f"--root={out / 'demos' / TASK}", f"--repo-id=local/{TASK}",
    ]  # fmt: skip


def _finetune(out: Path) -> list[str]:
    init = [f"--policy.path={_checkpoint(out, 'hop_prior')}"]
    return _train(out, "hop_bc", out / "demos" / TASK, f"local/{TASK}", init)


def _evaluate(out: Path) -> list[str]:
    return [
        str(BIN / "lerobot-eval"), f"--policy.path={_checkpoint(out, 'hop_bc')}", f"--env.type={TASK}",
        "--env.episode_length=200", "--eval.n_episodes=2", "--eval.batch_size=1",
        "--policy.device=cpu", f"--output_dir={out / 'eval'}",
    ]  # fmt: skip


STAGES = (
    # hop-retarget resumes from its finished chunks; envs.record writes its dataset only when complete
    Stage("retarget", lambda out: out / "retarget" / "dataset" / "meta" / "info.json", _retarget),
    Stage("pretrain", lambda out: _checkpoint(out, "hop_prior"), _pretrain, lambda out: out / "hop_prior"),
    Stage("demos", lambda out: out / "demos" / TASK / "meta" / "info.json", _demos),
    Stage("finetune", lambda out: _checkpoint(out, "hop_bc"), _finetune, lambda out: out / "hop_bc"),
    Stage("evaluate", lambda out: out / "eval" / "eval_info.json", _evaluate, lambda out: out / "eval"),
)


def run_stage(stage: Stage, out: Path) -> None:
    if stage.done(out).exists():
        console.print(f"[green]✓ {stage.name}[/] already done ({stage.done(out)})")
        return
    leftovers = stage.leftovers(out) if stage.leftovers is not None else None
    if leftovers is not None and leftovers.exists():
        console.print(f"[yellow]removing an interrupted {stage.name} run: {leftovers}[/]")
        shutil.rmtree(leftovers)
    command = stage.command(out)
    console.rule(f"[bold]{stage.name}")
    console.print(f"[dim]$ {shlex.join(command)}[/]")
    started = time.perf_counter()
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    result = subprocess.run(command, env=env)
    # hop-retarget exits 2 when some clips failed but a dataset was still written.
    if result.returncode != 0 and not (stage.name == "retarget" and stage.done(out).exists()):
        raise SystemExit(f"demo stage '{stage.name}' failed with exit status {result.returncode}")
    console.print(f"[green]✓ {stage.name}[/] in {time.perf_counter() - started:.0f} s")


def report(out: Path) -> None:
    lines = [f"outputs under {out}/"]
    summary = out / "retarget" / "summary.json"
    if summary.exists():
        s = json.loads(summary.read_text())
        lines.append(
            f"retarget: {s['kept']}/{s['attempts']} attempts kept from {s['clips']} clips -> "
            f"{s['dataset']} (plots: {out / 'retarget'}/*.png)"
        )
    for run in ("hop_prior", "hop_bc"):
        if _checkpoint(out, run).exists():
            lines.append(f"{run}: {_checkpoint(out, run)}")
    evaluation = out / "eval" / "eval_info.json"
    if evaluation.exists():
        overall = json.loads(evaluation.read_text())["overall"]
        lines.append(
            f"eval on {TASK}: success {overall['pc_success']:.0f}% over {overall['n_episodes']} episodes "
            f"(videos: {out / 'eval' / 'videos'}) — a demo-scale policy, not a trained one"
        )
    console.rule("[bold]done")
    console.print("\n".join(lines))


def main(argv: list[str] | None = None) -> None:
    formatter = argparse.RawDescriptionHelpFormatter
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=formatter)
    parser.add_argument("--out", type=Path, default=Path("outputs/demo"))
    parser.add_argument("--stages", default=",".join(s.name for s in STAGES))
    args = parser.parse_args(argv)
    wanted = args.stages.split(",")
    unknown = set(wanted) - {s.name for s in STAGES}
    if unknown:
        parser.error(f"unknown stages {sorted(unknown)}; choose from {[s.name for s in STAGES]}")
    for stage in STAGES:
        if stage.name in wanted:
            run_stage(stage, args.out)
    report(args.out)


if __name__ == "__main__":
    main()
