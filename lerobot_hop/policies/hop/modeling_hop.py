"""HOP policy: a GPT-2-style causal transformer over a history of (proprio, object) tokens.

Per control step t the model sees two tokens, proprio_t = Linear(state_t) and object_t =
PointNet(point cloud_t) (or a CNN over a depth image), each plus a learned embedding of t. Tokens are
interleaved (p_0, o_0, p_1, o_1, ...) under a causal mask, and a linear head on o_t predicts a_t, so
one forward pass trains every position and the last position gives the next action at inference.
"""

from functools import cache

import torch
import torch.nn.functional as F
from lerobot.policies.diffusion.modeling_diffusion import SpatialSoftmax
from lerobot.policies.pretrained import PreTrainedPolicy
from lerobot.utils.constants import ACTION, OBS_STATE
from torch import Tensor, nn

from .configuration_hop import HOPConfig


class PointNetEncoder(nn.Module):
    """Per-point MLP with ELU, then max-pool over points: (..., N, 3) -> (..., d).

    Computed as `mlp(points).amax(-2)` is, at less cost: the last ELU is increasing and the last bias
    is the same for every point, so both move after the max-pool, and the pool's backward is a scatter
    to each channel's winning point (no ELU, bias or mask over the (..., N, d) scores).
    """

    def __init__(self, hidden_dims: list[int], out_dim: int):
        super().__init__()
        layers: list[nn.Module] = []
        in_dim = 3
        for width in hidden_dims:
            layers += [nn.Linear(in_dim, width), nn.ELU()]
            in_dim = width
        layers += [nn.Linear(in_dim, out_dim), nn.ELU()]
        self.mlp = nn.Sequential(*layers)

    def forward(self, points: Tensor) -> Tensor:
        last, activation = self.mlp[-2], self.mlp[-1]
        scores = F.linear(self.mlp[:-2](points), last.weight)  # (..., N, d), bias left out
        return activation(scores.max(dim=-2).values + last.bias)


class DepthEncoder(nn.Module):
    """Area downsampling, four stride-2 conv layers with ELU, a pooling of the last map, linear.

    (..., C, H, W) -> (..., d). Convolutions run channels-last (about twice as fast on CPUs).
    `norm` "group" puts a GroupNorm (up to 8 groups) after each convolution, Diffusion Policy's choice:
    a depth frame is mostly a constant table, and normalising each map over the image turns the
    object's small change of level into unit-scale features.
    `pooling` "mean" averages the map over the image, which keeps what is seen but not where;
    "spatial_softmax" keeps where: the expected image position of each of `keypoints` learned
    feature maps (Finn et al. 2016; Diffusion Policy's encoder, LeRobot's `SpatialSoftmax`).
    """

    def __init__(
        self,
        in_channels: int,
        channels: list[int],
        out_dim: int,
        downsample: int = 1,
        pooling: str = "mean",
        image_size: tuple[int, int] | None = None,
        keypoints: int = 32,
        norm: str = "none",
    ):
        super().__init__()
        if norm not in ("none", "group"):
            raise ValueError(f"norm must be 'none' or 'group', got {norm!r}.")
        self.downsample = nn.AvgPool2d(downsample) if downsample > 1 else nn.Identity()
        layers: list[nn.Module] = []
        for width in channels:
            layers.append(nn.Conv2d(in_channels, width, kernel_size=3, stride=2, padding=1))
            if norm == "group":
                layers.append(nn.GroupNorm(min(8, width), width))
            layers.append(nn.ELU())
            in_channels = width
        self.conv = nn.Sequential(*layers)
        if pooling == "mean":
            self.pool = nn.Sequential(nn.AdaptiveAvgPool2d(1), nn.Flatten(-3))
            pooled = in_channels
        elif pooling == "spatial_softmax":
            if image_size is None:
                raise ValueError("spatial_softmax pooling needs the image size.")
            with torch.no_grad():
                shape = self.conv(self.downsample(torch.zeros(1, layers[0].in_channels, *image_size))).shape
            self.pool = nn.Sequential(SpatialSoftmax(shape[1:], num_kp=keypoints), nn.Flatten(-2))
            pooled = 2 * keypoints
        else:
            raise ValueError(f"pooling must be 'mean' or 'spatial_softmax', got {pooling!r}.")
        self.proj = nn.Linear(pooled, out_dim)

    def forward(self, images: Tensor) -> Tensor:
        lead = images.shape[:-3]
        images = images.flatten(0, -4).contiguous(memory_format=torch.channels_last)
        features = self.pool(self.conv(self.downsample(images)))
        return self.proj(features).unflatten(0, lead)


class CausalSelfAttention(nn.Module):
    def __init__(self, dim: int, n_heads: int, dropout: float):
        super().__init__()
        self.n_heads = n_heads
        self.qkv = nn.Linear(dim, 3 * dim)
        self.proj = nn.Linear(dim, dim)
        self.dropout = dropout

    def forward(self, x: Tensor, attn_mask: Tensor | None, last_only: bool = False) -> Tensor:
        """Attention under `attn_mask` (B, 1, n, n), or causal where it is None; for the last query
        alone with `last_only` (it sees every key, so only padding can mask it)."""
        b, n, d = x.shape
        q, k, v = self.qkv(x).view(b, n, 3, self.n_heads, d // self.n_heads).permute(2, 0, 3, 1, 4)
        causal = attn_mask is None and not last_only
        if last_only:
            q = q[:, :, -1:]
            attn_mask = None if attn_mask is None else attn_mask[..., -1:, :]
        dropout = self.dropout if self.training else 0.0
        # CPU bf16 attention (autocast's choice) is ~5x slower than fp32 here (torch 2.11); no-op on GPU.
        with torch.autocast("cpu", enabled=False):
            if x.is_cpu:
                q, k, v = q.float(), k.float(), v.float()
            y = F.scaled_dot_product_attention(
                q, k, v, attn_mask=attn_mask, dropout_p=dropout, is_causal=causal
            )
        return self.proj(y.transpose(1, 2).reshape(b, q.shape[2], d))


class Block(nn.Module):
    """GPT-2 block: pre-LayerNorm attention and MLP, each with a residual."""

    def __init__(self, dim: int, n_heads: int, mlp_ratio: int, dropout: float):
        super().__init__()
        self.ln_1 = nn.LayerNorm(dim)
        self.attn = CausalSelfAttention(dim, n_heads, dropout)
        self.ln_2 = nn.LayerNorm(dim)
        self.mlp = nn.Sequential(
            nn.Linear(dim, mlp_ratio * dim),
            nn.GELU(approximate="tanh"),
            nn.Linear(mlp_ratio * dim, dim),
            nn.Dropout(dropout),
        )

    def forward(self, x: Tensor, attn_mask: Tensor | None, last_only: bool = False) -> Tensor:
        """(B, n, d) -> (B, n, d), or (B, 1, d) for the last token with `last_only`."""
        attended = self.attn(self.ln_1(x), attn_mask, last_only)
        x = (x[:, -1:] if last_only else x) + attended
        return x + self.mlp(self.ln_2(x))


class HOPTransformer(nn.Module):
    """The network on normalised tensors: state (B, T, S), object obs (B, T, ...) -> actions (B, T, A)."""

    def __init__(self, config: HOPConfig):
        super().__init__()
        self.config = config
        d = config.dim_model
        state_dim = config.robot_state_feature.shape[0]
        action_dim = config.action_feature.shape[0]
        self.proprio_proj = nn.Linear(state_dim, d)
        if config.uses_pointcloud:
            self.object_encoder = PointNetEncoder(config.pointnet_hidden_dims, d)
        else:
            channels, *image_size = config.input_features[config.object_feature_key].shape
            self.object_encoder = DepthEncoder(
                channels,
                config.depth_channels,
                d,
                config.depth_downsample,
                config.depth_pooling,
                tuple(image_size),
                config.depth_keypoints,
                config.depth_norm,
            )
        self.object_mask_token = nn.Parameter(torch.zeros(d))
        self.time_embedding = nn.Parameter(torch.zeros(config.n_obs_steps, d))
        self.ln_in = nn.LayerNorm(d)
        self.drop = nn.Dropout(config.dropout)
        self.blocks = nn.ModuleList(
            Block(d, config.n_heads, config.mlp_ratio, config.dropout) for _ in range(config.n_layers)
        )
        self.ln_f = nn.LayerNorm(d)
        self.action_head = nn.Linear(d, action_dim)
        self.apply(self._init_weights)
        nn.init.normal_(self.time_embedding, std=0.02)

    @staticmethod
    def _init_weights(module: nn.Module) -> None:
        if isinstance(module, nn.Linear):
            nn.init.normal_(module.weight, std=0.02)
            nn.init.zeros_(module.bias)

    def encode_object(self, obj: Tensor) -> Tensor:
        """Object embedding per step, (B, T, d); the learned placeholder when the object is masked."""
        if self.config.mask_object_observation:
            return self.object_mask_token.expand(*obj.shape[:2], -1)
        return self.object_encoder(obj)

    def embed_steps(self, state: Tensor, obj: Tensor) -> Tensor:
        """Token pairs (B, T, 2, d) = (proprio, object) of each step, before the time embedding.

        A step's pair depends on that step alone, so closed-loop control computes it once per step.
        """
        return torch.stack([self.proprio_proj(state), self.encode_object(obj)], dim=2)

    def decode(self, steps: Tensor, is_pad: Tensor | None = None, last_only: bool = False) -> Tensor:
        """Actions (B, T, A) from the token pairs of a (B, T) context; (B, 1, A) of the last step alone
        with `last_only` (the last block then runs for the last token only: what inference needs).

        `is_pad` (B, T) marks steps that lie outside the episode: no token attends to them (each
        token still attends to itself, so padded rows stay finite; their outputs are meaningless).
        """
        b, t = steps.shape[:2]
        if t > self.config.n_obs_steps:
            raise ValueError(f"Context of {t} steps exceeds n_obs_steps={self.config.n_obs_steps}.")
        # A shorter context is the tail of a full one. The time embedding moves with the window, so
        # every token changes as it slides: the blocks run on all of them (no KV cache).
        tokens = steps + self.time_embedding[-t:, None]
        x = self.drop(self.ln_in(tokens.reshape(b, 2 * t, -1)))

        attn_mask = None  # causal
        if is_pad is not None:
            n = 2 * t
            causal = torch.ones(n, n, dtype=torch.bool, device=x.device).tril()
            key_ok = (~is_pad).repeat_interleave(2, dim=1)[:, None, None, :]
            eye = torch.eye(n, dtype=torch.bool, device=x.device)
            attn_mask = (causal & key_ok) | eye
        for i, block in enumerate(self.blocks):
            x = block(x, attn_mask, last_only and i == len(self.blocks) - 1)
        # Tokens run p_0, o_0, ..., p_t, o_t: the last one is the last step's object token.
        object_tokens = self.ln_f(x) if last_only else self.ln_f(x).view(b, t, 2, -1)[:, :, 1]
        return self.action_head(object_tokens)

    def forward(
        self, state: Tensor, obj: Tensor, is_pad: Tensor | None = None, last_only: bool = False
    ) -> tuple[Tensor, Tensor]:
        """Returns (actions (B, T, A), object embeddings (B, T, d)); see `decode` for the options."""
        steps = self.embed_steps(state, obj)
        return self.decode(steps, is_pad, last_only), steps[:, :, 1]


@cache
def has_fast_bf16(device_type: str) -> bool:
    """Whether bf16 matmuls run natively (and so faster than fp32) on this kind of device."""
    if device_type == "cuda":
        return torch.cuda.is_bf16_supported()
    if device_type == "cpu":
        return torch.cpu._is_amx_tile_supported() or torch.cpu._is_avx512_bf16_supported()
    return False


HISTORY_TOKENS = "tokens"  # a window's per-step (proprio, object) token pairs (B, T, 2, d)
HISTORY_IS_PAD = f"{OBS_STATE}_is_pad"  # (B, T): steps before the episode start (as in a training batch)


class HistoryWindow:
    """The last `steps` steps of B episodes running side by side, as the policy reads them: a window
    that starts with an episode is left-padded with its first step and the padding is masked
    (`HISTORY_IS_PAD`), as LeRobot pads a training window at an episode start. One window serves
    `HOPPolicy.select_action` (token pairs only) and the PPO agent (the observations as well)."""

    def __init__(self, keys: tuple[str, ...], steps: int):
        self.keys = keys
        self.steps = steps
        self.buffers: dict[str, Tensor] = {}

    def push(self, step: dict[str, Tensor], new_episode: Tensor) -> dict[str, Tensor]:
        """Append one step (B, ...) per key; rows with `new_episode` start over. Returns (B, T, ...)."""
        if not self.buffers:  # first call: every row starts an episode
            new_episode = torch.ones_like(new_episode)
            self.buffers = {k: step[k].unsqueeze(1).repeat_interleave(self.steps, 1) for k in self.keys}
            self.buffers[HISTORY_IS_PAD] = new_episode.unsqueeze(1).repeat_interleave(self.steps, 1)
        for key in self.keys:
            latest = step[key].unsqueeze(1)
            window = torch.cat([self.buffers[key][:, 1:], latest], dim=1)
            window[new_episode] = latest[new_episode]  # padding holds the first step, masked
            self.buffers[key] = window
        pad = self.buffers[HISTORY_IS_PAD]
        pad = torch.cat([pad[:, 1:], torch.zeros_like(pad[:, :1])], dim=1)
        pad[new_episode] = True
        pad[:, -1] = False
        self.buffers[HISTORY_IS_PAD] = pad
        return dict(self.buffers)


class HOPPolicy(PreTrainedPolicy):
    """HOP's causal transformer prior as a LeRobot policy (pretraining, BC finetuning, PPO actor)."""

    config_class = HOPConfig
    name = "hop"

    def __init__(self, config: HOPConfig, **kwargs):
        # kwargs: make_policy passes dataset_stats / dataset_meta; normalisation lives in the processor.
        super().__init__(config)
        config.validate_features()
        self.config = config
        self.model = HOPTransformer(config)
        self.reset()

    def get_optim_params(self) -> dict:
        return self.parameters()

    def reset(self) -> None:
        """Forget the observation history; call on every env reset."""
        self._history = HistoryWindow((HISTORY_TOKENS,), self.config.n_obs_steps)

    def _inputs(self, batch: dict[str, Tensor]) -> tuple[Tensor, Tensor]:
        state = batch[OBS_STATE]
        if self.training and self.config.proprio_noise_std > 0:
            state = state + self.config.proprio_noise_std * torch.randn_like(state)
        return state, batch[self.config.object_feature_key]

    def _step_is_pad(self, batch: dict[str, Tensor]) -> Tensor | None:
        """Steps outside the episode, from the LeRobot `<key>_is_pad` masks of the inputs and action."""
        masks = [
            batch[f"{key}_is_pad"]
            for key in (OBS_STATE, self.config.object_feature_key, ACTION)
            if f"{key}_is_pad" in batch
        ]
        if not masks:
            return None
        return torch.stack(masks).any(dim=0)

    def forward(self, batch: dict[str, Tensor], reduction: str = "mean") -> tuple[Tensor, dict]:
        """L1 loss between predicted and dataset actions at every non-padded step of the context."""
        is_pad = self._step_is_pad(batch)
        target = batch[ACTION]
        with torch.autocast(target.device.type, torch.bfloat16, enabled=self._bf16_training(target.device)):
            pred, _ = self.model(*self._inputs(batch), is_pad=is_pad)
        pred = pred.float()
        valid = torch.ones(target.shape[:2], device=target.device) if is_pad is None else (~is_pad).float()
        per_step = (pred - target).abs().mean(dim=-1) * valid
        per_sample = per_step.sum(dim=1) / valid.sum(dim=1).clamp(min=1)
        if reduction == "none":
            return per_sample, {}
        loss = per_step.sum() / valid.sum().clamp(min=1)
        return loss, {"l1_loss": loss.item()}

    def _bf16_training(self, device: torch.device) -> bool:
        precision = self.config.train_precision
        if not self.training or precision == "fp32":
            return False
        return precision == "bf16" or has_fast_bf16(device.type)

    @torch.no_grad()
    def predict_action_chunk(self, batch: dict[str, Tensor], **kwargs) -> Tensor:
        """Actions (B, 1, A) at the last step of a (B, T, ...) normalised history batch."""
        pred, _ = self.model(*self._inputs(batch), is_pad=self._step_is_pad(batch), last_only=True)
        return pred

    @torch.no_grad()
    def select_action(self, batch: dict[str, Tensor], **kwargs) -> Tensor:
        """Append one normalised observation (B, ...) to the history and return the next action (B, A).

        The history keeps each step's token pair, so a call encodes one observation, not the window.
        """
        state, obj = self._inputs(batch)
        if obj.dim() == (2 if self.config.uses_pointcloud else 3):  # unbatched, from a single env
            obj = obj.unsqueeze(0)
        tokens = self.embed_steps({OBS_STATE: state[:, None], self.config.object_feature_key: obj[:, None]})
        same_episode = torch.zeros(state.shape[0], dtype=torch.bool, device=state.device)
        return self.action_from_history(self._history.push({HISTORY_TOKENS: tokens[:, 0]}, same_episode))

    @torch.no_grad()
    def embed_steps(self, batch: dict[str, Tensor]) -> Tensor:
        """Token pairs (B, T, 2, d) of normalised observations (B, T, ...): what a `HistoryWindow`
        caches under `HISTORY_TOKENS`, so acting encodes each observation once."""
        return self.model.embed_steps(batch[OBS_STATE], batch[self.config.object_feature_key])

    @torch.no_grad()
    def action_from_history(self, history: dict[str, Tensor]) -> Tensor:
        """The next normalised action (B, A) from a `HistoryWindow`'s token pairs and padding mask."""
        return self.model.decode(history[HISTORY_TOKENS], history[HISTORY_IS_PAD], last_only=True)[:, -1]

    def action_mean_and_embedding(self, batch: dict[str, Tensor]) -> tuple[Tensor, Tensor]:
        """For a PPO actor/critic: normalised action mean (B, A) and the object embedding (B, d) at the
        last step of a (B, T, ...) normalised history. Gradients flow (detach the embedding for a critic).
        """
        pred, object_embedding = self.model(
            batch[OBS_STATE],
            batch[self.config.object_feature_key],
            is_pad=self._step_is_pad(batch),
            last_only=True,
        )
        return pred[:, -1], object_embedding[:, -1]
