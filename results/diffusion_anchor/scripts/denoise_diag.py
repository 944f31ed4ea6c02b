"""Per-timestep denoising quality: x0 estimate from one UNet call at noise level t, on training frames."""

# Paths refer to the original run folder outputs/diffusion_probe/ (its outputs are no longer present).

import sys

import numpy as np
import torch
from lerobot.datasets import LeRobotDataset
from lerobot.policies.diffusion.modeling_diffusion import DiffusionPolicy
from lerobot.policies.factory import make_pre_post_processors

torch.manual_seed(0)
ckpt = sys.argv[1]
policy = DiffusionPolicy.from_pretrained(ckpt).eval()
cfg = policy.config
pre, post = make_pre_post_processors(cfg, pretrained_path=ckpt)
dt = {
    "observation.state": [i / 20 for i in cfg.observation_delta_indices],
    "observation.environment_state": [i / 20 for i in cfg.observation_delta_indices],
    "action": [i / 20 for i in cfg.action_delta_indices],
}
ds = LeRobotDataset(
    "local/hop_open_cabinet_n50_s0", root="outputs/diffusion_probe/demos_cabinet", delta_timestamps=dt
)
idx = np.random.default_rng(0).choice(len(ds), 128, replace=False)
items = [ds[int(i)] for i in idx]
batch = {k: torch.stack([it[k] for it in items]) for k in items[0] if isinstance(items[0][k], torch.Tensor)}
batch["task"] = [it["task"] for it in items]
nb = pre(batch)
d = policy.diffusion
x0 = nb["action"]
cond = d._prepare_global_conditioning(
    {k: nb[k] for k in ("observation.state", "observation.environment_state")}
)
sch = d.noise_scheduler
ab = sch.alphas_cumprod
print(f"normalised action target: mean |x0| {x0.abs().mean():.3f}")
with torch.no_grad():
    for t in [0, 5, 10, 20, 30, 50, 70, 90, 99]:
        eps = torch.randn_like(x0)
        tt = torch.full((len(x0),), t, dtype=torch.long)
        noisy = sch.add_noise(x0, eps, tt)
        out = d.unet(noisy.transpose(1, 2) if False else noisy, tt, global_cond=cond)
        if cfg.prediction_type == "epsilon":
            x0h = (noisy - (1 - ab[t]).sqrt() * out) / ab[t].sqrt()
            lossv = ((out - eps) ** 2).mean()
        else:
            x0h = out
            lossv = ((out - x0) ** 2).mean()
        # shuffled conditioning: does the prediction depend on the observation?
        out2 = d.unet(noisy, tt, global_cond=cond[torch.randperm(len(cond))])
        x0h2 = (
            (noisy - (1 - ab[t]).sqrt() * out2) / ab[t].sqrt() if cfg.prediction_type == "epsilon" else out2
        )
        print(
            f"t={t:3d} abar={ab[t]:.4f} loss={lossv:.4f} "
            f"|x0hat-x0| norm={(x0h - x0).abs().mean():.4f} "
            f"(shuffled cond {(x0h2 - x0).abs().mean():.4f})"
        )
