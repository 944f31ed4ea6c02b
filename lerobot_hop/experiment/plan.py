"""The experiment as units: every command is the one a user would type (hop-retarget, lerobot-train,
`lerobot_hop.envs.record`, lerobot-eval), each writing to its own folder under the output dir:

    corpus/                                   hop-retarget of the synthetic clips
    priors/{hop,hand_only}/                   lerobot-train --policy.type=hop (pretraining)
    demos/<task>/n<N>_s<seed>/                scripted-expert demos (seed-dependent, arm-independent)
    runs/<task>/<arm>/n<N>_s<seed>/train/     BC: lerobot-train on those demos, a checkpoint every save_freq
    runs/<task>/<arm>/n<N>_s<seed>/val/<step>/         lerobot-eval of each checkpoint, validation seeds
    runs/<task>/<arm>/n<N>_s<seed>/selected/           the best of them on validation (`select`)
    runs/<task>/<arm>/n<N>_s<seed>/eval_<condition>/   lerobot-eval of that checkpoint, test seeds
    runs/<task>/<arm>/n<N>_s<seed>/eval_step<S>/       the checkpoint at eval.equal_budget_step, tested

Without validation episodes (eval.validation_episodes=0) the final checkpoint is the one tested.

The depth setting (arms `config.DEPTH_ARMS`) adds its own units beside these, never changing them:

    corpus_depth/                             hop-retarget --retarget.depth=true (same clips)
    priors/hop_depth/                         pretraining on it, --policy.object_observation=depth
    demos/<task>/depth_n<N>_s<seed>/          the same demos recorded with the env's depth image
    runs/<task>/<depth arm>/...               BC on those, lerobot-eval --env.obs_type=pointcloud_pixels
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from fnmatch import fnmatch
from pathlib import Path

from lerobot_hop.envs.configs import CONDITION_FLAGS
from lerobot_hop.experiment.config import (
    BASELINE_ARMS,
    PRIOR_OF_ARM,
    ExperimentConfig,
    TaskRuns,
    TrainingConfig,
    observation_of,
)
from lerobot_hop.experiment.ledger import Ledger, Result
from lerobot_hop.experiment.units import Unit
from lerobot_hop.features import DEPTH_IMAGE, ENVIRONMENT_STATE, NUM_POINTS, STATE
from lerobot_hop.robot.model import NUM_JOINTS

BIN = Path(sys.executable).parent
CORPUS_REPO_ID = "local/hop_corpus"
DEPTH_CORPUS_REPO_ID = "local/hop_corpus_depth"
DEPTH_SIZE = 128  # the envs' and the depth corpus's default depth_size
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
    evals: dict[str, Unit]  # condition -> test evaluation of the tested checkpoint
    validations: dict[int, Unit]  # checkpoint step -> its validation evaluation (none: no selection)
    select: Unit | None = None  # picks the tested checkpoint from the validations
    equal_budget: Unit | None = None  # test evaluation (nominal) of the checkpoint at equal_budget_step

    @property
    def observation(self) -> str:
        return observation_of(self.arm)

    @property
    def units(self) -> list[Unit]:
        """In the order they run: train, validations, select, the tests."""
        selection = [self.select] if self.select else []
        tests = [*self.evals.values(), *([self.equal_budget] if self.equal_budget else [])]
        return [self.train, *self.validations.values(), *selection, *tests]


def checkpoint_in(train_dir: Path, step: int | None = None) -> Path:
    """lerobot-train's checkpoint at `step` under its output dir (6-digit folders), or its last one."""
    name = "last" if step is None else f"{step:06d}"
    return train_dir / "checkpoints" / name / "pretrained_model"


def checkpoint(unit: Unit, step: int | None = None) -> Path:
    """A train unit's checkpoint at `step`, or its last one."""
    return checkpoint_in(unit.workdir, step)


def tested_checkpoint(run_dir: Path) -> Path:
    """Where `select` links the checkpoint chosen on validation."""
    return run_dir / "selected" / "pretrained_model"


def _train_unit(
    name: str, command: list[str], out: Path, needs: tuple[Unit, ...], exclusive: bool = False
) -> Unit:
    """lerobot-train as a unit; an interrupted run goes on from its last checkpoint (--resume=true)."""
    train_config = checkpoint_in(out) / "train_config.json"
    resume = [
        sys.executable,
        "-m",
        "lerobot_hop.policies.hop.train",
        f"--config_path={train_config}",
        "--resume=true",
    ]
    return Unit(
        name, command, out, needs, env=ENV, resume_command=resume, resume_marker=train_config,
        exclusive=exclusive,
    )  # fmt: skip


def _train_command(
    cfg: ExperimentConfig,
    training: TrainingConfig,
    init: list[str],
    dataset_root: Path,
    repo_id: str,
    out: Path,
    seed: int,
    hop: bool,
) -> list[str]:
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


def _hop_init(cfg: ExperimentConfig, *flags: str) -> list[str]:
    """A hop network from initialisation (a prior or a scratch arm), at the experiment's size."""
    net = cfg.hop
    return [
        "--policy.type=hop", f"--policy.dim_model={net.dim_model}", f"--policy.n_layers={net.n_layers}",
        f"--policy.n_heads={net.n_heads}",
        f"--policy.pointnet_hidden_dims=[{','.join(map(str, net.pointnet_hidden_dims))}]", *flags,
    ]  # fmt: skip


def _depth_object(cfg: ExperimentConfig) -> list[str]:
    """The hop policy's depth CNN for the depth networks (their datasets also hold the point cloud)."""
    net = cfg.hop
    widths = ",".join(map(str, net.depth_channels))
    return [
        "--policy.object_observation=depth", f"--policy.depth_channels=[{widths}]",
        f"--policy.depth_pooling={net.depth_pooling}", f"--policy.depth_norm={net.depth_norm}",
    ]  # fmt: skip


def corpus_repo_id(depth: bool) -> str:
    return DEPTH_CORPUS_REPO_ID if depth else CORPUS_REPO_ID


def corpus_unit(cfg: ExperimentConfig, depth: bool = False) -> Unit:
    """The retargeted corpus; with `depth`, the same clips and attempts with a depth image per step."""
    out = cfg.output_dir / ("corpus_depth" if depth else "corpus")
    command = [
        sys.executable, "-m", "lerobot_hop.retarget.run", "--clips.source=synthetic",
        f"--clips.num={cfg.corpus.num_clips}", f"--attempts={cfg.corpus.attempts}",
        f"--chunk_size={cfg.corpus.chunk_size}", f"--output_dir={out}",
        f"--repo_id={corpus_repo_id(depth)}", f"--retarget.randomization.init_pose={cfg.corpus.init_pose}",
        f"--retarget.optimizer.init_smoothness={cfg.corpus.init_smoothness}",
    ]  # fmt: skip
    if depth:
        command.append("--retarget.depth=true")
    # hop-retarget resumes from its finished chunks; exit 2 = some clips failed, the rest exported
    name = "corpus depth" if depth else "corpus"
    return Unit(name, command, out, resumes=True, ok_exit_codes=(0, 2), env=ENV)


def prior_unit(cfg: ExperimentConfig, prior: str, corpus: Unit) -> Unit:
    flags = {"hop_depth": _depth_object(cfg), "hand_only": ["--policy.mask_object_observation=true"]}
    init = _hop_init(cfg, *flags.get(prior, []))
    out = cfg.output_dir / "priors" / prior
    dataset = corpus.workdir / "dataset"
    repo_id = corpus_repo_id(depth=prior == "hop_depth")
    command = _train_command(cfg, cfg.pretrain, init, dataset, repo_id, out, seed=0, hop=True)
    return _train_unit(f"pretrain {prior}", command, out, needs=(corpus,))


def demos_unit(
    cfg: ExperimentConfig, task: str, num_demos: int, seed: int, observation: str = "pointcloud"
) -> Unit:
    """The demos of one (task, N, seed); "depth" records them with the env's depth image (same seeds,
    so the same episodes)."""
    depth = observation == "depth"
    out = cfg.output_dir / "demos" / task / f"{'depth_' if depth else ''}n{num_demos}_s{seed}"
    command = [
        sys.executable, "-m", "lerobot_hop.envs.record", f"--env.type={task}", f"--num_demos={num_demos}",
        f"--root={out}", f"--repo_id={demos_repo_id(task, num_demos, seed, observation)}",
        f"--seed={DEMO_SEED_STRIDE * (seed + 1)}",
    ]  # fmt: skip
    if depth:
        command.append("--env.obs_type=pointcloud_pixels")
    name = f"demos {task}{' depth' if depth else ''} n{num_demos} s{seed}"
    return Unit(name, command, out, env=ENV)


def demos_repo_id(task: str, num_demos: int, seed: int, observation: str = "pointcloud") -> str:
    return f"local/{task}_{'depth_' if observation == 'depth' else ''}n{num_demos}_s{seed}"


# What LeRobot's baselines observe of the object without an image: the flattened point cloud as their
# environment_state (the demos also hold it as observation.pointcloud, which they would load too).
LOW_DIM_FEATURES = {
    STATE: {"type": "STATE", "shape": [NUM_JOINTS]},
    ENVIRONMENT_STATE: {"type": "ENV", "shape": [NUM_POINTS * 3]},
}


def _normalization(mode_of: dict[str, str]) -> str:
    """--policy.normalization_mapping: LeRobot leaves a feature type missing from it unnormalised."""
    return f"--policy.normalization_mapping={json.dumps(mode_of)}"


def _act_init(cfg: ExperimentConfig) -> list[str]:
    """ACT as its recipe normalises: every input and the action by mean and std."""
    a = cfg.act
    return [
        "--policy.type=act", f"--policy.dim_model={a.dim_model}",
        f"--policy.dim_feedforward={a.dim_feedforward}", f"--policy.chunk_size={a.chunk_size}",
        f"--policy.n_action_steps={a.n_action_steps}",
        f"--policy.input_features={json.dumps(LOW_DIM_FEATURES)}",
        _normalization({"VISUAL": "MEAN_STD", "STATE": "MEAN_STD", "ENV": "MEAN_STD", "ACTION": "MEAN_STD"}),
    ]  # fmt: skip


def _diffusion_init(cfg: ExperimentConfig, depth: bool) -> list[str]:
    d = cfg.diffusion
    init = [
        "--policy.type=diffusion", f"--policy.down_dims=[{','.join(map(str, d.down_dims))}]",
        f"--policy.n_obs_steps={d.n_obs_steps}", f"--policy.horizon={d.horizon}",
        f"--policy.n_action_steps={d.n_action_steps}",
        f"--policy.noise_scheduler_type={d.noise_scheduler_type}",
        f"--policy.num_inference_steps={d.num_inference_steps}",
        f"--policy.prediction_type={d.prediction_type}",
        f"--policy.optimizer_lr={d.image_lr if depth else d.lr}",
        f"--policy.scheduler_warmup_steps={d.image_warmup_steps if depth else d.warmup_steps}",
    ]  # fmt: skip
    if not depth:  # Diffusion Policy's low-dim recipe (LeRobot's pusht keypoints): inputs to [-1, 1]
        modes = {"VISUAL": "MEAN_STD", "STATE": "MIN_MAX", "ENV": "MIN_MAX", "ACTION": "MIN_MAX"}
        return [*init, f"--policy.input_features={json.dumps(LOW_DIM_FEATURES)}", _normalization(modes)]
    # Proprio and the depth image only (the demos also hold the point cloud, which diffusion
    # would take as environment_state). LeRobot's image path: a ResNet-18 from scratch with
    # GroupNorm (Diffusion Policy's choice without pretrained weights); it takes 3 channels, so
    # the image is declared (3, H, W) and ImageNet's per-channel stats (the default
    # --dataset.use_imagenet_stats=true) normalise the (1, H, W) depth frames into 3 channels.
    features = {
        STATE: {"type": "STATE", "shape": [NUM_JOINTS]},
        DEPTH_IMAGE: {"type": "VISUAL", "shape": [3, DEPTH_SIZE, DEPTH_SIZE]},
    }
    init += [
        f"--policy.input_features={json.dumps(features)}", "--dataset.use_imagenet_stats=true",
        "--policy.pretrained_backbone_weights=null", "--policy.use_group_norm=true",
        f"--policy.resize_shape=[{','.join(map(str, d.resize_shape))}]",
        f"--policy.crop_ratio={d.crop_ratio}",
        f"--policy.spatial_softmax_num_keypoints={d.spatial_softmax_num_keypoints}",
    ]  # fmt: skip
    return init


def bc_unit(
    cfg: ExperimentConfig,
    runs: TaskRuns,
    arm: str,
    num_demos: int,
    seed: int,
    demos: Unit,
    priors: dict[str, Unit],
) -> Unit:
    out = cfg.output_dir / "runs" / runs.task / arm / f"n{num_demos}_s{seed}" / "train"
    needs: tuple[Unit, ...] = (demos,)
    baseline = arm in BASELINE_ARMS
    if arm == "act":
        init = _act_init(cfg)
    elif baseline:
        init = _diffusion_init(cfg, depth=arm == "diffusion_depth")
    elif arm == "hop_scratch":
        init = _hop_init(cfg)
    elif arm == "hop_depth_scratch":
        init = _hop_init(cfg, *_depth_object(cfg))
    else:
        prior = priors[PRIOR_OF_ARM[arm]]
        init = [f"--policy.path={checkpoint(prior)}"]
        if arm == "hand_only_pretrained":  # finetune with the object: its PointNet starts untrained
            init.append("--policy.mask_object_observation=false")
        needs += (prior,)
    repo_id = demos_repo_id(runs.task, num_demos, seed, observation_of(arm))
    training = cfg.training(arm)
    command = _train_command(cfg, training, init, demos.workdir, repo_id, out, seed, hop=not baseline)
    name = f"bc {runs.task} {arm} n{num_demos} s{seed}"
    return _train_unit(name, command, out, needs, exclusive=arm in cfg.exclusive_arms)


def _eval_unit(
    cfg: ExperimentConfig,
    name: str,
    policy: Path,
    out: Path,
    needs: tuple[Unit, ...],
    task: str,
    arm: str,
    condition: str = "nominal",
    validation: bool = False,
) -> Unit:
    e = cfg.eval
    episodes, seed = (e.validation_episodes, e.validation_seed) if validation else (e.n_episodes, e.seed)
    command = [
        str(BIN / "lerobot-eval"), f"--policy.path={policy}", f"--env.type={task}",
        f"--env.episode_length={e.episode_length}", f"--env.render_size={e.render_size}",
        f"--env.camera_episodes={0 if validation else e.filmed_episodes}",
        f"--eval.n_episodes={episodes}", f"--eval.batch_size={e.batch_size}", f"--seed={seed}",
        f"--policy.device={cfg.device}", f"--output_dir={out}", *CONDITION_FLAGS[condition],
    ]  # fmt: skip
    if observation_of(arm) == "depth":
        command.append("--env.obs_type=pointcloud_pixels")
    if arm == "diffusion_depth":  # its ResNet takes 3 channels: the grey depth image, repeated
        command.append("--env.depth_channels=3")
    return Unit(name, command, out, needs=needs, env=ENV)


def drop_unfilmed_videos(unit: Unit) -> list[Path]:
    """Delete an evaluation's videos of episodes the env did not film; returns what was deleted.

    lerobot-eval writes a video of each of its first 10 episodes whatever the env renders (its
    `max_episodes_rendered` is fixed); past `--env.camera_episodes` the env renders black frames,
    whose videos are noise, so an unfilmed episode leaves no file."""
    filmed = next(
        (int(a.split("=", 1)[1]) for a in unit.command if a.startswith("--env.camera_episodes=")), None
    )
    videos = unit.workdir / "videos"
    if filmed is None or not videos.is_dir():
        return []
    unfilmed = [p for p in videos.rglob("eval_episode_*.mp4") if int(p.stem.rsplit("_", 1)[1]) >= filmed]
    for path in unfilmed:
        path.unlink()
    for folder in sorted((p for p in videos.rglob("*") if p.is_dir()), reverse=True):  # deepest first
        if not any(folder.iterdir()):
            folder.rmdir()
    if not any(videos.iterdir()):
        videos.rmdir()
    return unfilmed


def run_units_of(
    cfg: ExperimentConfig,
    runs: TaskRuns,
    arm: str,
    num_demos: int,
    seed: int,
    demos: Unit,
    priors: dict[str, Unit],
) -> Run:
    """A BC run's units: train, validate each checkpoint, select, test (per condition, equal budget)."""
    train = bc_unit(cfg, runs, arm, num_demos, seed, demos, priors)
    run_dir, label = train.workdir.parent, train.name.removeprefix("bc ")
    validations, select, tested = {}, None, checkpoint(train)
    if cfg.eval.validation_episodes:
        for step in cfg.training(arm).checkpoint_steps():
            out = run_dir / "val" / f"{step:06d}"
            name = f"validate {label} step {step}"
            validations[step] = _eval_unit(
                cfg, name, checkpoint(train, step), out, (train,), runs.task, arm, validation=True
            )
        keep = [] if cfg.eval.equal_budget_step is None else [cfg.eval.equal_budget_step]
        command = [
            sys.executable, "-m", "lerobot_hop.experiment.select", f"--validation_dir={run_dir / 'val'}",
            f"--checkpoints_dir={train.workdir / 'checkpoints'}", f"--output_dir={run_dir / 'selected'}",
            f"--keep_steps={json.dumps(keep)}",
        ]  # fmt: skip
        select = Unit(f"select {label}", command, run_dir / "selected", needs=tuple(validations.values()))
        tested = tested_checkpoint(run_dir)
    needs = (select or train,)
    evals = {
        condition: _eval_unit(
            cfg,
            f"eval {label} {condition}",
            tested,
            run_dir / f"eval_{condition}",
            needs,
            runs.task,
            arm,
            condition,
        )
        for condition in runs.conditions
    }
    equal_budget = None
    if cfg.eval.equal_budget_step is not None:
        step = cfg.eval.equal_budget_step
        equal_budget = _eval_unit(
            cfg,
            f"eval {label} step {step}",
            checkpoint(train, step),
            run_dir / f"eval_step{step}",
            needs,
            runs.task,
            arm,
        )
    return Run(runs.task, arm, num_demos, seed, train, evals, validations, select, equal_budget)


def build_plan(cfg: ExperimentConfig) -> tuple[list[Unit], list[Run]]:
    """All units in a runnable order (each unit's inputs before it), and the BC runs they make up.

    Runs come in config order, each whole (training, validations, selection, then every test), so a
    run finishes inside the session that trained it and its checkpoints are never needed again; a
    corpus, prior or demo set comes just before the first run that reads it (so a setting listed
    last, e.g. depth, builds its inputs only then)."""
    corpora = {depth: corpus_unit(cfg, depth) for depth in (False, True)}
    priors = {prior: prior_unit(cfg, prior, corpora[prior == "hop_depth"]) for prior in cfg.priors}
    units: list[Unit] = []
    planned: set[Path] = set()

    def add(unit: Unit) -> None:
        for need in unit.needs:
            if need.workdir not in planned:
                add(need)
        units.append(unit)
        planned.add(unit.workdir)

    runs: list[Run] = []
    for task_runs in cfg.tasks:
        for num_demos in task_runs.num_demos:
            for seed in task_runs.seeds:
                for arm in task_runs.arms:
                    demos = demos_unit(cfg, task_runs.task, num_demos, seed, observation_of(arm))
                    run = run_units_of(cfg, task_runs, arm, num_demos, seed, demos, priors)
                    for unit in run.units:
                        add(unit)
                    runs.append(run)
    return units, runs


def results_of(cfg: ExperimentConfig, units: list[Unit], runs: list[Run]) -> list[Result]:
    """The units whose outcomes the ledger records: each prior's training, and each BC run's training,
    validations, selection and tests."""
    results = []
    for unit in units:
        if unit.workdir.parent == cfg.output_dir / "priors":
            fields = {"steps": cfg.pretrain.steps, "batch_size": cfg.pretrain.batch_size,
                      "log_freq": cfg.pretrain.log_freq}  # fmt: skip
            cell = {"prior": unit.workdir.name}
            results.append(Result(unit, "train", cell, "train", fields, checkpoint=checkpoint(unit)))
    for run in runs:
        cell = {"task": run.task, "arm": run.arm, "num_demos": run.num_demos, "seed": run.seed}
        training = cfg.training(run.arm)
        fields = {"steps": training.steps, "batch_size": training.batch_size, "log_freq": training.log_freq}
        results.append(Result(run.train, "train", cell, "train", fields))
        for step, unit in run.validations.items():
            results.append(Result(unit, "validation", cell, f"val_{step:06d}", {"step": step}))
        if run.select is not None:
            selected = tested_checkpoint(run.select.workdir.parent)
            results.append(Result(run.select, "selection", cell, "selection", {}, checkpoint=selected))
        final = {} if run.select is not None else {"checkpoint_step": training.steps}
        for condition, unit in run.evals.items():
            fields = {"condition": condition, **final}
            results.append(Result(unit, "test", cell, f"test_{condition}", fields, selection=run.select))
        if run.equal_budget is not None:
            step = cfg.eval.equal_budget_step
            fields = {"condition": "nominal", "checkpoint_step": step, "equal_budget": True}
            results.append(Result(run.equal_budget, "test", cell, f"test_step{step}", fields))
    return results


def needed_by(units: list[Unit], patterns: list[str]) -> list[Unit]:
    """The units whose names match a pattern (fnmatch), with everything they need, in plan order."""
    wanted = [u for u in units if any(fnmatch(u.name, p) for p in patterns)]
    if not wanted:
        raise SystemExit(f"no unit of the plan is named like {patterns} (see --dry_run=true)")
    keep, stack = set(), list(wanted)
    while stack:
        unit = stack.pop()
        if unit.workdir not in keep:
            keep.add(unit.workdir)
            stack.extend(unit.needs)
    return [u for u in units if u.workdir in keep]


def ledger_of(cfg: ExperimentConfig, units: list[Unit], runs: list[Run]) -> Ledger:
    """The ledger of this plan's results."""
    return Ledger(cfg.ledger_dir, cfg.release_dir, cfg.output_dir, units, results_of(cfg, units, runs))
