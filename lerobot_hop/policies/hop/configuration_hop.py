"""Configuration of the HOP policy: a causal transformer over a 16-step proprio + object history.

Defaults follow the HOP paper and code (CoRL 2024); see DESIGN.md §4 "HOP policy".
"""

from dataclasses import dataclass, field

from lerobot.configs import FeatureType, NormalizationMode, PreTrainedConfig
from lerobot.optim import AdamWConfig
from lerobot.optim.schedulers import CosineAnnealingWithWarmupSchedulerConfig
from lerobot.utils.constants import ACTION, OBS_STATE

OBS_POINTCLOUD = "observation.pointcloud"


@PreTrainedConfig.register_subclass("hop")
@dataclass
class HOPConfig(PreTrainedConfig):
    """HOP policy configuration.

    The object observation is `observation.pointcloud` (N, 3) when the dataset has it, otherwise a
    single depth image (e.g. `observation.image`, (1, H, W)) encoded by a small CNN;
    `object_observation="depth"` picks the image even beside a point cloud, so one retargeted
    corpus exported with depth pretrains both priors.
    """

    # Context length in control steps; the transformer sees 2 tokens per step.
    n_obs_steps: int = 16

    # State and action are scaled to [-1, 1] by "dataset" min/max (LeRobot MIN_MAX, rebuilt from the
    # task dataset when finetuning) or by the robot's "joint_limits" (HOP's choice: the same scaling
    # for pretraining and every task). The point cloud stays raw xyz (metres); see processor_hop.
    normalize_by: str = "dataset"
    normalization_mapping: dict[str, NormalizationMode] = field(
        default_factory=lambda: {
            "STATE": NormalizationMode.MIN_MAX,
            "ACTION": NormalizationMode.MIN_MAX,
            "VISUAL": NormalizationMode.MEAN_STD,
        }
    )

    # Transformer (GPT-2 style, pre-LayerNorm blocks).
    dim_model: int = 192
    n_layers: int = 4
    n_heads: int = 4
    mlp_ratio: int = 4
    dropout: float = 0.0

    # Which object observation: "auto" (the point cloud where there is one), "pointcloud", "depth".
    object_observation: str = "auto"

    # Object encoders.
    pointnet_hidden_dims: list[int] = field(default_factory=lambda: [64, 64])
    depth_channels: list[int] = field(default_factory=lambda: [16, 32, 64, 64])
    # The depth CNN sees the image area-averaged by this factor (2: a 128x128 frame as 64x64, ~5x less
    # compute for the 16 frames of every window; 1 keeps full resolution).
    depth_downsample: int = 2
    # How the CNN's last feature map becomes the object token: "mean" (a global average: what, not
    # where) or "spatial_softmax" (the image position of `depth_keypoints` learned feature maps).
    depth_pooling: str = "spatial_softmax"
    depth_keypoints: int = 32
    # "group": a GroupNorm after each convolution (Diffusion Policy's), which rescales the object's
    # small change of depth level to unit-scale features; "none" feeds the raw activations on.
    depth_norm: str = "group"

    # Training-time Gaussian noise on the normalised proprio input (0 disables it).
    proprio_noise_std: float = 0.1

    # Hand-only prior ablation (paper §5.3): the object token carries no observation, only a learned
    # placeholder, so the prior is trained on proprio history alone.
    mask_object_observation: bool = False

    # Autocast of forward() in training mode: "bf16" runs it in bfloat16 (weights, loss and optimiser
    # stay fp32; a short run reaches the fp32 loss, tests/policies), "fp32" does not, "auto" is bf16
    # where the device has bf16 matmul units (CUDA, CPUs with AMX/AVX512-BF16). Inference stays fp32.
    train_precision: str = "auto"

    # Training preset.
    optimizer_lr: float = 1e-4
    optimizer_weight_decay: float = 1e-2
    optimizer_grad_clip_norm: float = 0.25
    # "constant" (HOP's code) or "cosine": linear warmup, then cosine annealing to zero over the run,
    # which lets short few-demo BC runs end at a small step size.
    scheduler: str = "constant"
    scheduler_warmup_steps: int = 100

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.dim_model % self.n_heads != 0:
            raise ValueError(f"dim_model ({self.dim_model}) must be divisible by n_heads ({self.n_heads}).")
        if self.n_obs_steps < 1:
            raise ValueError(f"n_obs_steps must be >= 1, got {self.n_obs_steps}.")
        if self.train_precision not in ("auto", "bf16", "fp32"):
            raise ValueError(f"train_precision must be auto, bf16 or fp32, got {self.train_precision!r}.")
        if self.scheduler not in ("constant", "cosine"):
            raise ValueError(f"scheduler must be 'constant' or 'cosine', got {self.scheduler!r}.")
        if self.depth_downsample < 1:
            raise ValueError(f"depth_downsample must be >= 1, got {self.depth_downsample}.")
        if self.depth_pooling not in ("mean", "spatial_softmax"):
            raise ValueError(f"depth_pooling must be mean or spatial_softmax, got {self.depth_pooling!r}.")
        if self.depth_norm not in ("none", "group"):
            raise ValueError(f"depth_norm must be none or group, got {self.depth_norm!r}.")
        if self.object_observation not in ("auto", "pointcloud", "depth"):
            raise ValueError(
                f"object_observation must be auto, pointcloud or depth, got {self.object_observation!r}."
            )
        if self.normalize_by not in ("dataset", "joint_limits"):
            raise ValueError(f"normalize_by must be 'dataset' or 'joint_limits', got {self.normalize_by!r}.")
        if self.normalize_by == "joint_limits":
            # The joint-limit step scales state and action; LeRobot's normaliser must leave them alone.
            self.normalization_mapping = {
                **self.normalization_mapping,
                "STATE": NormalizationMode.IDENTITY,
                "ACTION": NormalizationMode.IDENTITY,
            }

    @property
    def object_feature_key(self) -> str:
        """The input key the object token is computed from."""
        has_cloud = bool(self.input_features) and OBS_POINTCLOUD in self.input_features
        if self.object_observation == "pointcloud" or (self.object_observation == "auto" and has_cloud):
            return OBS_POINTCLOUD
        images = sorted(self.image_features)
        if len(images) != 1:
            raise ValueError(
                f"HOP needs '{OBS_POINTCLOUD}' or exactly one depth image feature; got images {images}."
            )
        return images[0]

    @property
    def uses_pointcloud(self) -> bool:
        return self.object_feature_key == OBS_POINTCLOUD

    def validate_features(self) -> None:
        if self.robot_state_feature is None:
            raise ValueError(f"HOP needs '{OBS_STATE}' among the input features.")
        if self.action_feature is None:
            raise ValueError(f"HOP needs '{ACTION}' among the output features.")
        key = self.object_feature_key
        if key not in self.input_features:
            raise ValueError(f"object_observation={self.object_observation!r} needs '{key}' in the dataset.")
        shape = tuple(self.input_features[key].shape)
        if key == OBS_POINTCLOUD:
            if len(shape) != 2 or shape[1] != 3:
                raise ValueError(f"'{OBS_POINTCLOUD}' must have shape (N, 3), got {shape}.")
        elif self.input_features[key].type is not FeatureType.VISUAL or len(shape) != 3:
            raise ValueError(f"Depth image '{key}' must be a (C, H, W) visual feature, got {shape}.")

    def get_optimizer_preset(self) -> AdamWConfig:
        return AdamWConfig(
            lr=self.optimizer_lr,
            weight_decay=self.optimizer_weight_decay,
            grad_clip_norm=self.optimizer_grad_clip_norm,
        )

    def get_scheduler_preset(self) -> CosineAnnealingWithWarmupSchedulerConfig | None:
        if self.scheduler == "cosine":
            return CosineAnnealingWithWarmupSchedulerConfig(num_warmup_steps=self.scheduler_warmup_steps)
        return None

    @property
    def observation_delta_indices(self) -> list[int]:
        return list(range(1 - self.n_obs_steps, 1))

    @property
    def action_delta_indices(self) -> list[int]:
        # The target at step t is the action taken at t, for every step of the context.
        return list(range(1 - self.n_obs_steps, 1))

    @property
    def reward_delta_indices(self) -> None:
        return None

    def wrap_training_dataset(self, dataset):
        """The training dataset as HOP reads it: batched 16-step windows from column tensors, items
        identical to LeRobot's (`fast_reader`). Called by a lerobot-train that has the hook proposed in
        docs/upstream/training_dataset_hook.md; LeRobot's reader serves the batches elsewhere."""
        from lerobot_hop.policies.hop.fast_reader import windowed

        return windowed(dataset)
