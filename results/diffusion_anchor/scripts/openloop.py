"""Open-loop fit of a diffusion checkpoint on training frames: loss, and action error of sampled chunks."""

# Paths refer to the original run folder outputs/diffusion_probe/ (its outputs are no longer present).

import json
import sys

import numpy as np
import torch
from lerobot.datasets import LeRobotDataset
from lerobot.policies.diffusion.modeling_diffusion import DiffusionPolicy
from lerobot.policies.factory import make_pre_post_processors

torch.manual_seed(0)
ckpt = sys.argv[1]
n = int(sys.argv[2]) if len(sys.argv) > 2 else 256
policy = DiffusionPolicy.from_pretrained(ckpt).eval()
cfg = policy.config
pre, post = make_pre_post_processors(cfg, pretrained_path=ckpt)
fps = 20
dt = {
    "observation.state": [i / fps for i in cfg.observation_delta_indices],
    "observation.environment_state": [i / fps for i in cfg.observation_delta_indices],
    "action": [i / fps for i in cfg.action_delta_indices],
}
ds = LeRobotDataset(
    "local/hop_open_cabinet_n50_s0", root="outputs/diffusion_probe/demos_cabinet", delta_timestamps=dt
)
idx = np.random.default_rng(0).choice(len(ds), n, replace=False)
items = [ds[int(i)] for i in idx]
batch = {k: torch.stack([it[k] for it in items]) for k in items[0] if isinstance(items[0][k], torch.Tensor)}
batch["task"] = [it["task"] for it in items]
raw_action = batch["action"].clone()
raw_state = batch["observation.state"].clone()
nb = pre(batch)
envn = nb["observation.environment_state"]
print(
    f"normalised env_state: min {envn.min():.3f} max {envn.max():.3f}",
    "state: min {:.3f} max {:.3f}".format(nb["observation.state"].min(), nb["observation.state"].max()),
)
with torch.no_grad():
    losses = [policy.forward(dict(nb))[0].item() for _ in range(5)]
print(f"train-frame loss (5 draws): {np.mean(losses):.4f}", cfg.prediction_type)
o = cfg.n_obs_steps - 1
target = raw_action[:, o : o + cfg.n_action_steps]  # what select_action executes: actions t..t+7
with torch.no_grad():
    for steps in [cfg.num_inference_steps, 100] if "--100" in sys.argv else [cfg.num_inference_steps]:
        policy.diffusion.num_inference_steps = steps
        chunk = policy.diffusion.generate_actions(
            {k: nb[k] for k in ("observation.state", "observation.environment_state")}
        )
        acts = torch.stack([post(chunk[:, j]) for j in range(chunk.shape[1])], 1)
        err = (acts - target).abs().mean().item()
        err0 = (acts[:, 0] - target[:, 0]).abs().mean().item()
        print(f"DDIM {steps} steps: |pred-demo| mean {err:.4f} rad (first action {err0:.4f})")
hold = (raw_state[:, -1:, :] - target).abs().mean().item()
with open("outputs/diffusion_probe/demos_cabinet/meta/stats.json") as f:
    mean_a = torch.tensor(json.load(f)["action"]["mean"])
print(
    f"hold-current-state baseline {hold:.4f} rad; "
    f"dataset-mean-action baseline {(mean_a - target).abs().mean().item():.4f} rad"
)
