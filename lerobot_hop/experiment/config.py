"""What one HOP experiment runs: the corpus, the two priors, the BC arms per task, the evaluation.

A scale (`configs/<scale>.yaml`: demo, ci, ci_depth, table_pilot, cpu, paper) is one of these written
down; the command line overrides any field (draccus), e.g. `--bc.steps=2000 --device=cuda`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from lerobot_hop.envs.configs import CONDITIONS

# BC arms (paper §5, real-robot table): the prior finetuned, the same network from scratch, the
# hand-only prior finetuned (its object encoder starts untrained), and LeRobot's diffusion policy and
# ACT (the flattened point cloud as their environment_state), all observing the object point cloud;
# then the depth setting (the paper's real-robot table is the depth one): the prior pretrained on the
# depth corpus finetuned, the same network from scratch, and LeRobot's diffusion on the same depth
# images. Each arm observes one thing.
POINTCLOUD_ARMS = ("hop_pretrained", "hop_scratch", "hand_only_pretrained", "diffusion", "act")
DEPTH_ARMS = ("hop_depth_pretrained", "hop_depth_scratch", "diffusion_depth")
ARMS = POINTCLOUD_ARMS + DEPTH_ARMS
# LeRobot's own policies: trained on the `baseline` budget with their own optimiser and lr schedule
BASELINE_ARMS = ("diffusion", "act", "diffusion_depth")
PRIOR_OF_ARM = {
    "hop_pretrained": "hop",
    "hand_only_pretrained": "hand_only",
    "hop_depth_pretrained": "hop_depth",
}
PRIORS = ("hop", "hand_only", "hop_depth")
# the evaluation conditions that apply to each task (held-out objects only where the task has an
# object set; the disturbance wherever an object is held)
TASK_CONDITIONS = {
    "hop_grasp_lift": CONDITIONS,
    "hop_lift_throw": CONDITIONS,
    "hop_grasp_drop": ("nominal", "disturbance"),
    "hop_grasp_pour": ("nominal", "disturbance"),
    "hop_open_cabinet": ("nominal",),
}
CONFIGS_DIR = Path(__file__).parent / "configs"


def observation_of(arm: str) -> str:
    """What an arm's policy observes of the object: "pointcloud" or "depth" (image)."""
    return "depth" if arm in DEPTH_ARMS else "pointcloud"


@dataclass
class CorpusConfig:
    """The pretraining corpus: synthetic clips retargeted by `hop-retarget`.

    init_pose and init_smoothness (`RandomizationConfig`, `OptimizerConfig`) decide in which
    inverse-kinematics branch the corpus's arm works, so the corpus command states them and they are
    part of its fingerprint (and of every prior's trained on it)."""

    num_clips: int = 16
    attempts: int = 4
    chunk_size: int = 2
    init_pose: str = "ready"
    init_smoothness: float = 1e-3


@dataclass
class TrainingConfig:
    """One lerobot-train budget; the same numbers apply to every arm that uses it."""

    steps: int = 300
    batch_size: int = 32
    # a checkpoint every save_freq steps, each scored on the validation episodes (None: only the
    # final checkpoint, which is then the one tested)
    save_freq: int | None = None
    log_freq: int = 50
    num_workers: int = 0
    # hop's optimiser; the baselines keep their LeRobot presets (diffusion: Adam 1e-4, cosine with
    # 500 warmup steps over the run; ACT: AdamW 1e-5, constant)
    lr: float = 1e-4
    scheduler: str = "constant"  # or "cosine"

    def checkpoint_steps(self) -> list[int]:
        """The steps lerobot-train saves a checkpoint at (every save_freq, and the last)."""
        every = self.save_freq or self.steps
        return sorted({*range(every, self.steps + 1, every), self.steps})


@dataclass
class HopNetworkConfig:
    """The hop network's size, for every hop network trained from initialisation: the priors and the
    scratch arms alike (a pretrained arm inherits its prior's). The defaults are the policy's own
    (`HOPConfig`); the demo shrinks it so that a 2-core machine trains it in minutes."""

    dim_model: int = 192
    n_layers: int = 4
    n_heads: int = 4
    pointnet_hidden_dims: list[int] = field(default_factory=lambda: [64, 64])
    depth_channels: list[int] = field(default_factory=lambda: [16, 32, 64, 64])  # the depth networks' CNN
    depth_pooling: str = "spatial_softmax"
    depth_norm: str = "group"


@dataclass
class DiffusionArmConfig:
    """LeRobot's diffusion policy, sized for a CPU (its 266M-parameter default is ~12 s a step here).

    It predicts the clean action chunk (`prediction_type` "sample", which Diffusion Policy's code
    offers beside its default "epsilon") at a peak lr of 1e-3 after 100 warmup steps: with epsilon
    prediction at CPU budgets its denoiser had not learnt to use the observation (0/20 on open
    cabinet after 5000 steps; swapping the observation for another frame's left its estimate
    unchanged), while the sample objective solved it in 1500 steps (30/30).
    results/diffusion_anchor/FINDINGS.md has the measurements."""

    down_dims: list[int] = field(default_factory=lambda: [64, 128, 256])
    n_obs_steps: int = 2
    horizon: int = 16
    n_action_steps: int = 8
    noise_scheduler_type: str = "DDIM"
    num_inference_steps: int = 10
    prediction_type: str = "sample"
    lr: float = 1.0e-3
    warmup_steps: int = 100
    # diffusion_depth only: its ResNet-18 sees the depth image resized to `resize_shape` (64x64: the
    # resolution the hop depth CNN sees, its depth_downsample 2), randomly cropped to crop_ratio of it
    # in training (centre crop at eval), as Diffusion Policy does
    resize_shape: list[int] = field(default_factory=lambda: [64, 64])
    crop_ratio: float = 0.875
    spatial_softmax_num_keypoints: int = 32
    # and trains at Diffusion Policy's image recipe (LeRobot's preset: lr 1e-4, 500 warmup steps): at
    # the lr above its ResNet's features collapse to one constant within 100 steps and the policy
    # ignores the image (results/diffusion_depth_probe/FINDINGS.md)
    image_lr: float = 1.0e-4
    image_warmup_steps: int = 500


@dataclass
class ActArmConfig:
    """LeRobot's ACT on the CPU: its defaults (4 encoder layers, 1 decoder layer, 8 heads, the VAE with
    a 32-d latent and KL weight 10, AdamW 1e-5) with a narrower transformer and shorter chunks; its
    default (512 wide, 3200 feed-forward, 100-step chunks) is ~15 s a step here. A chunk is 1 s at
    20 Hz, and half of it runs before the next query (diffusion runs 8 of its 16)."""

    dim_model: int = 256
    dim_feedforward: int = 1024
    chunk_size: int = 20
    n_action_steps: int = 10


@dataclass
class TaskRuns:
    """The grid of BC runs on one task: arm x number of demos x seed, each evaluated per condition.

    Depth arms train on demos recorded with the env's depth image and are evaluated with it
    (obs_type=pointcloud_pixels); the others on point-cloud demos. The two demo sets of a seed hold
    the same episodes (same expert, same seeds)."""

    task: str = "hop_grasp_lift"
    num_demos: list[int] = field(default_factory=lambda: [50])
    seeds: list[int] = field(default_factory=lambda: [0])
    arms: list[str] = field(default_factory=lambda: ["hop_pretrained", "hop_scratch"])
    conditions: list[str] = field(default_factory=lambda: ["nominal"])


@dataclass
class EvalConfig:
    """lerobot-eval settings, identical for every arm. Test episodes start at seed `seed`; a run's
    checkpoints are scored on `validation_episodes` others from `validation_seed`, and the best one
    (`lerobot_hop.experiment.select`) is the one tested. Demo seeds overlap neither."""

    n_episodes: int = 10
    batch_size: int = 1
    seed: int = 1000
    episode_length: int = 600
    render_size: int = 256  # lerobot-eval films its first 10 episodes at this size
    # LeRobot >= 0.7: test episodes filmed per evaluation (later ones record black frames, so their
    # software-GL rendering costs nothing); validation films none
    filmed_episodes: int = 10
    validation_episodes: int = 10  # 0: no selection, the final checkpoint is tested
    validation_seed: int = 5000
    # also test every arm's checkpoint at this step (the equal-budget table); None: none
    equal_budget_step: int | None = None

    def __post_init__(self) -> None:
        test = range(self.seed, self.seed + self.n_episodes)
        validation = range(self.validation_seed, self.validation_seed + self.validation_episodes)
        if set(test) & set(validation):
            raise ValueError(f"validation seeds {validation} overlap the test seeds {test}")


@dataclass
class ExperimentConfig:
    scale: str = "demo"
    output_dir: Path | None = None  # default: outputs/experiment/<scale>
    publish_dir: Path | None = None  # also copy results.json/.md and the plots here (e.g. results/cpu)
    # Markdown pages (README.md) whose paper-table block (`report.PAPER_TABLE_BLOCK`) publishing
    # rewrites from the ledger, so a page never shows a cell the ledger does not hold
    paper_table_pages: list[Path] = field(default_factory=list)
    # the results ledger (`ledger`): records of every finished result, and the released priors;
    # default: inside output_dir (a scale whose results are published sets results/ledger, results/priors)
    ledger_dir: Path | None = None
    release_dir: Path | None = None
    commit_results: bool = False  # git-commit each record (and release) as soon as it is written
    # what prices the equal-compute table: one `benchmarks/baselines.py` run's fp32 s/step per arm
    # (every arm timed on one machine in one command); None, or an arm it lacks: that arm's logged
    # training seconds, which come from whichever machine ran each run
    step_costs: Path | None = None
    device: str = "cpu"  # training and evaluation device (cuda on a GPU machine)
    corpus: CorpusConfig = field(default_factory=CorpusConfig)
    pretrain: TrainingConfig = field(default_factory=TrainingConfig)
    bc: TrainingConfig = field(default_factory=TrainingConfig)  # the hop arms' finetuning
    baseline: TrainingConfig = field(default_factory=TrainingConfig)  # diffusion and ACT (BASELINE_ARMS)
    act_training: TrainingConfig | None = None  # ACT's own budget (None: the baseline's)
    hop: HopNetworkConfig = field(default_factory=HopNetworkConfig)
    diffusion: DiffusionArmConfig = field(default_factory=DiffusionArmConfig)
    act: ActArmConfig = field(default_factory=ActArmConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    tasks: list[TaskRuns] = field(default_factory=lambda: [TaskRuns()])
    # units run at once (each as soon as its inputs are done; each unit's torch gets cores // jobs
    # threads): 2 keeps both cores of this machine busy through the grid's independent runs
    jobs: int = 1
    # arms whose training runs alone on every core (`Unit.exclusive`): one whose run on one core would
    # outlast a session, and so never finish where a session's end takes its checkpoints away
    exclusive_arms: list[str] = field(default_factory=list)
    dry_run: bool = False  # print the plan (every command) and stop
    # run only the units whose names match one of these shell patterns (e.g. "pretrain *") and what
    # they need: a part of the grid while the rest waits (a prior to release, one arm's runs)
    only: list[str] | None = None
    report_only: bool = False  # run nothing: report (and publish) the evaluations finished so far

    def __post_init__(self) -> None:
        if self.jobs < 1:
            raise ValueError(f"jobs must be >= 1, got {self.jobs}")
        unknown = sorted(set(self.exclusive_arms) - set(ARMS))
        if unknown:
            raise ValueError(f"exclusive_arms: unknown arms {unknown}; choose from {ARMS}")
        if self.output_dir is None:
            self.output_dir = Path("outputs/experiment") / self.scale
        self.ledger_dir = self.ledger_dir or self.output_dir / "ledger"
        self.release_dir = self.release_dir or self.output_dir / "releases"
        for runs in self.tasks:
            if runs.task not in TASK_CONDITIONS:
                raise ValueError(f"unknown task {runs.task!r}; choose from {sorted(TASK_CONDITIONS)}")
            unknown_arms = set(runs.arms) - set(ARMS)
            if unknown_arms:
                raise ValueError(f"{runs.task}: unknown arms {sorted(unknown_arms)}; choose from {ARMS}")
            allowed = TASK_CONDITIONS[runs.task]
            unknown_conditions = set(runs.conditions) - set(allowed)
            if unknown_conditions:
                unknown = sorted(unknown_conditions)
                raise ValueError(f"{runs.task}: conditions {unknown} do not apply; choose from {allowed}")

        step = self.eval.equal_budget_step
        arms = {arm for runs in self.tasks for arm in runs.arms}
        for arm in sorted(arms):
            if step is not None and step not in self.training(arm).checkpoint_steps():
                raise ValueError(f"eval.equal_budget_step={step} is not a checkpoint step of arm {arm}")

    def training(self, arm: str) -> TrainingConfig:
        """The budget an arm trains on."""
        if arm == "act" and self.act_training is not None:
            return self.act_training
        return self.baseline if arm in BASELINE_ARMS else self.bc

    @property
    def priors(self) -> list[str]:
        """The priors some arm finetunes, in a fixed order."""
        wanted = {PRIOR_OF_ARM[arm] for runs in self.tasks for arm in runs.arms if arm in PRIOR_OF_ARM}
        return [prior for prior in PRIORS if prior in wanted]
