"""Configuration of `python -m lerobot_hop.rl` (draccus: every field is a `--flag`; `--config_path`
reads a scale file such as `lerobot_hop/rl/configs/cpu.yaml`).

PPO defaults are HOP's finetuning run (scripts/finetune/finetune_grasp.sh with
cfg/train/AllegroXarmNewPPO.yaml): Adam lr 1e-5 adapted by KL (target 0.02, within [1e-6, 1e-4]),
gamma 0.99, lambda 0.95, clip 0.2 for the ratio and the value, horizon 10, one pass in minibatches
of 512, critic coefficient 4, grad-norm 1.0, rewards x0.1, 200 critic-only gradient steps.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from lerobot.envs.configs import EnvConfig

from lerobot_hop.envs.configs import HopGraspLiftEnv

INITS = ("prior", "scratch")
ACTION_SPACES = ("absolute", "ema")


@dataclass
class PPOConfig:
    lr: float = 1e-5
    min_lr: float = 1e-6
    max_lr: float = 1e-4
    kl_target: float = 0.02
    gamma: float = 0.99
    lam: float = 0.95
    clip: float = 0.2
    horizon: int = 10  # env steps per env per rollout
    minibatch_size: int = 512
    epochs: int = 1  # passes over each rollout
    critic_coef: float = 4.0
    grad_norm: float = 1.0
    critic_warmup_steps: int = 200  # first gradient steps train the critic only, the actor frozen
    reward_scale: float = 0.1
    critic_hidden: list[int] = field(default_factory=lambda: [512, 256, 128])


@dataclass
class DAPGConfig:
    """DAPG (HOP's closest baseline): PPO plus a behaviour-cloning term on demonstrations, e.g. the
    retargeted corpus, weighted `weight * decay ** rollout` and dropped below `min_weight` (HOP's
    dapg config: 0.1, 0.999, 0.002). The term is the policy's own L1 loss over 16-step windows."""

    dataset_root: str | None = None  # a LeRobotDataset with the hop features; None: plain PPO
    repo_id: str = "local/hop"
    weight: float = 0.1
    decay: float = 0.999
    min_weight: float = 0.002
    batch_size: int = 64


@dataclass
class RLConfig:
    # The task, as for lerobot-eval: --env.type=hop_open_cabinet, --env.disturbance=true, ...
    env: EnvConfig = field(default_factory=HopGraspLiftEnv)
    # "prior": start from --policy_path (a `hop` pretrained_model folder). "scratch": the same network
    # freshly initialised (with --policy_path's config and normalisation if given, else HOP's
    # joint-limit scaling).
    init: str = "prior"
    policy_path: str | None = None
    # "absolute": actions are joint targets, as the prior was trained. "ema": the env gets an
    # exponential moving average of them (target = alpha * action + (1 - alpha) * previous target),
    # the smoothed action space HOP gave its from-scratch baseline (DexPBT).
    action_space: str = "absolute"
    ema_alpha: float = 0.15
    init_std: float | None = None  # exploration std in the normalised action space; None: HOP's
    num_envs: int = 8  # one subprocess each
    total_env_steps: int = 100_000
    eval_freq: int = 10_000  # env steps between evaluations (0: none)
    eval_episodes: int = 4
    eval_envs: int = 2
    save_freq: int = 20_000  # env steps between checkpoints (the last one is always saved)
    output_dir: Path = Path("outputs/rl")
    resume: bool = False  # continue from output_dir/checkpoints/last
    device: str = "cpu"
    seed: int = 0
    tensorboard: bool = True  # also write TensorBoard events when the package is installed
    ppo: PPOConfig = field(default_factory=PPOConfig)
    dapg: DAPGConfig = field(default_factory=DAPGConfig)

    def __post_init__(self) -> None:
        if self.init not in INITS:
            raise ValueError(f"init must be one of {INITS}, got {self.init!r}")
        if self.init == "prior" and not self.policy_path and not self.resume:
            raise ValueError("init=prior needs --policy_path (a hop pretrained_model folder)")
        if self.action_space not in ACTION_SPACES:
            raise ValueError(f"action_space must be one of {ACTION_SPACES}, got {self.action_space!r}")
        if self.init_std is None:  # HOP: 0.1, and 0.5 for the cabinet
            self.init_std = 0.5 if self.env.type == "hop_open_cabinet" else 0.1
