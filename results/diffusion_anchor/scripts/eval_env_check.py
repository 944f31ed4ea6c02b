"""Eval-time env_state normalisation: |normalised| on constant and varying dims vs dataset stats."""

# Paths refer to the original run folder outputs/diffusion_probe/ (its outputs are no longer present).

import json

import numpy as np
import torch

from lerobot_hop.envs.open_cabinet import OpenCabinetEnv

root = "outputs/diffusion_probe/demos_cabinet"
with open(f"{root}/meta/stats.json") as f:
    stats = json.load(f)["observation.environment_state"]
smin = torch.tensor(stats["min"], dtype=torch.float32)
smax = torch.tensor(stats["max"], dtype=torch.float32)
const = (smax - smin) == 0
print("const dims", int(const.sum()), "all z:", bool(const.reshape(100, 3)[:, 2].all()))
env = OpenCabinetEnv()
worst = 0
outside = []
for s in range(5000, 5010):
    obs, _ = env.reset(seed=s)
    rng = np.random.default_rng(s)
    for _t in range(60):
        a = obs.get("observation.state", None)
        q = env.joint_positions() + rng.normal(0, 0.05, 23)
        obs, *_ = env.step(q.astype(np.float32))
        e = torch.from_numpy(
            obs["environment_state"]
            if "environment_state" in obs
            else next(v for k, v in obs.items() if v.ndim == 1 and v.size == 300)
        )
        denom = torch.where(smax - smin == 0, torch.tensor(1e-8), smax - smin)
        n = 2 * (e - smin) / denom - 1
        worst = max(
            worst,
            float(n[const].abs().max()),
        )
        outside.append(float(n[~const].abs().max()))
print("obs keys", list(obs.keys()))
print("max |normalised| on constant dims at eval:", worst)
print("max |normalised| on varying dims at eval:", max(outside))
