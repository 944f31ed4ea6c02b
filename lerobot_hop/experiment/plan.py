"""The experiment as units: every command is the one a user would type (hop-retarget, lerobot-train,
`lerobot_hop.envs.record`, lerobot-eval), each writing to its own folder under the output dir:

    corpus/                                   hop-retarget of the synthetic clips
    priors/{hop,hand_only}/                   lerobot-train --policy.type=hop (pretraining)
    demos/<task>/n<N>_s<seed>/                scripted-expert demos (seed-dependent, arm-independent)
    runs/<task>/<arm>/n<N>_s<seed>/train/     BC: lerobot-train on those demos
    runs/<task>/<arm>/n<N>_s<seed>/eval_<condition>/   lerobot-eval of the final checkpoint
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

from lerobot_hop.experiment.config import (
    PRIOR_OF_ARM,
    ExperimentConfig,
    TaskRuns,
    TrainingConfig,
)
from lerobot_hop.experiment.units import Unit

BIN = Path(sys.executable).parent
CORPUS_REPO_ID = "local/hop_corpus"
# demo seeds of run seed s start here; evaluation seeds (EvalConfig.seed, 1000 + episode) stay below
DEMO_SEED_STRIDE = 10_000
ENV = {"HF_HUB_OFFLINE": "1", "MUJOCO_GL": "egl"}


@dataclass(frozen=True)
class Run:
    """One BC run of the grid and its evaluations."""

    task: str
    arm: str
    num_demos: int
    seed: int
    train: Unit
    evals: dict[str, Unit]


def checkpoint(unit: Unit) -> Path:
    return unit.workdir / "checkpoints" / "last" / "pretrained_model"


def _train_command(cfg: ExperimentConfig, training: TrainingConfig, init: list[str], dataset_root: Path,
                   repo_id: str, out: Path, seed: int, hop: bool) -> list[str]:  # fmt: skip
    command = [
        sys.executable, "-m", "lerobot_hop.policies.hop.train", *init,
        f"--dataset.repo_id={repo_id}", f"--dataset.root={dataset_root}",
        f"--policy.device={cfg.device}", "--policy.push_to_hub=false",
        f"--batch_size={training.batch_size}", f"--steps={training.steps}",
        f"--save_freq={training.save_freq or training.steps}", f"--log_freq={training.log_freq}",
        f"--num_workers={training.num_workers}", f"--seed={seed}", f"--output_dir={out}",
    ]  # fmt: skip
    if hop:
        command += [f"--policy.optimizer_lr={training.lr}", f"--policy.scheduler={training.scheduler}"]
    return command


def corpus_unit(cfg: ExperimentConfig) -> Unit:
    out = cfg.output_dir / "corpus"
    command = [
        sys.executable, "-m", "lerobot_hop.retarget.run", "--clips.source=synthetic",
        f"--clips.num={cfg.corpus.num_clips}", f"--attempts={cfg.corpus.attempts}",
        f"--chunk_size={cfg.corpus.chunk_size}", f"--output_dir={out}", f"--repo_id={CORPUS_REPO_ID}",
    ]  # fmt: skip
    # hop-retarget resumes from its finished chunks; exit 2 = some clips failed, the rest exported
    return Unit("corpus", command, out, resumes=True, ok_exit_codes=(0, 2), env=ENV)


def prior_unit(cfg: ExperimentConfig, prior: str, corpus: Unit) -> Unit:
    init = ["--policy.type=hop"] + (["--policy.mask_object_observation=true"] if prior == "hand_only" else [])
    out = cfg.output_dir / "priors" / prior
    dataset = corpus.workdir / "dataset"
    command = _train_command(cfg, cfg.pretrain, init, dataset, CORPUS_REPO_ID, out, seed=0, hop=True)
    return Unit(f"pretrain {prior}", command, out, needs=(corpus,), env=ENV)


def demos_unit(cfg: ExperimentConfig, task: str, num_demos: int, seed: int) -> Unit:
    out = cfg.output_dir / "demos" / task / f"n{num_demos}_s{seed}"
    command = [
        sys.executable, "-m", "lerobot_hop.envs.record", f"--env-type={task}", f"--num-demos={num_demos}",
        f"--root={out}", f"--repo-id={demos_repo_id(task, num_demos, seed)}",
        f"--seed={DEMO_SEED_STRIDE * (seed + 1)}",
    ]  # fmt: skip
    return Unit(f"demos {task} n{num_demos} s{seed}", command, out, env=ENV)


def demos_repo_id(task: str, num_demos: int, seed: int) -> str:
    return f"local/{task}_n{num_demos}_s{seed}"


def bc_unit(cfg: ExperimentConfig, runs: TaskRuns, arm: str, num_demos: int, seed: int, demos: Unit,
            priors: dict[str, Unit]) -> Unit:  # fmt: skip
    out = cfg.output_dir / "runs" / runs.task / arm / f"n{num_demos}_s{seed}" / "train"
    needs: tuple[Unit, ...] = (demos,)
    if arm == "diffusion":
        d = cfg.diffusion
        init = [
            "--policy.type=diffusion", f"--policy.down_dims=[{','.join(map(str, d.down_dims))}]",
            f"--policy.n_obs_steps={d.n_obs_steps}", f"--policy.horizon={d.horizon}",
            f"--policy.n_action_steps={d.n_action_steps}",
            f"--policy.noise_scheduler_type={d.noise_scheduler_type}",
            f"--policy.num_inference_steps={d.num_inference_steps}",
        ]  # fmt: skip
    elif arm == "hop_scratch":
        init = ["--policy.type=hop"]
    else:
        prior = priors[PRIOR_OF_ARM[arm]]
        init = [f"--policy.path={checkpoint(prior)}"]
        if arm == "hand_only_pretrained":  # finetune with the object: its PointNet starts untrained
            init.append("--policy.mask_object_observation=false")
        needs += (prior,)
    repo_id = demos_repo_id(runs.task, num_demos, seed)
    command = _train_command(cfg, cfg.bc, init, demos.workdir, repo_id, out, seed, hop=arm != "diffusion")
    return Unit(f"bc {runs.task} {arm} n{num_demos} s{seed}", command, out, needs=needs, env=ENV)


CONDITION_FLAGS = {
    "nominal": [],
    "disturbance": ["--env.disturbance=true"],
    "held_out": ["--env.object_set=heldout"],
}


def eval_unit(cfg: ExperimentConfig, train: Unit, task: str, condition: str) -> Unit:
    out = train.workdir.parent / f"eval_{condition}"
    e = cfg.eval
    command = [
        str(BIN / "lerobot-eval"), f"--policy.path={checkpoint(train)}", f"--env.type={task}",
        f"--env.episode_length={e.episode_length}", f"--env.render_size={e.render_size}",
        f"--eval.n_episodes={e.n_episodes}", f"--eval.batch_size={e.batch_size}", f"--seed={e.seed}",
        f"--policy.device={cfg.device}", f"--output_dir={out}", *CONDITION_FLAGS[condition],
    ]  # fmt: skip
    return Unit(f"eval {train.name.removeprefix('bc ')} {condition}", command, out, needs=(train,), env=ENV)


def build_plan(cfg: ExperimentConfig) -> tuple[list[Unit], list[Run]]:
    """All units in a runnable order (inputs first), and the BC runs they make up."""
    corpus = corpus_unit(cfg)
    priors = {prior: prior_unit(cfg, prior, corpus) for prior in cfg.priors}
    units = ([corpus] if priors else []) + list(priors.values())
    runs: list[Run] = []
    for task_runs in cfg.tasks:
        for num_demos in task_runs.num_demos:
            for seed in task_runs.seeds:
                demos = demos_unit(cfg, task_runs.task, num_demos, seed)
                units.append(demos)
                for arm in task_runs.arms:
                    train = bc_unit(cfg, task_runs, arm, num_demos, seed, demos, priors)
                    evals = {c: eval_unit(cfg, train, task_runs.task, c) for c in task_runs.conditions}
                    units += [train, *evals.values()]
                    runs.append(Run(task_runs.task, arm, num_demos, seed, train, evals))
    return units, runs
