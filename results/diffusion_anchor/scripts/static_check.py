"""Static demo-dataset checks: constant dims, stats vs data, action/state gaps, episode lengths."""

# Paths refer to the original run folder outputs/diffusion_probe/ (its outputs are no longer present).

import json

import numpy as np
from lerobot.datasets import LeRobotDataset

root = "outputs/diffusion_probe/demos_cabinet"
ds = LeRobotDataset("local/hop_open_cabinet_n50_s0", root=root)
print("frames", ds.num_frames, "episodes", ds.num_episodes, "fps", ds.fps)
print("features", {k: v["shape"] for k, v in ds.meta.features.items()})
t = ds.hf_dataset.with_format("numpy")
st = np.stack(t["observation.state"])
env = np.stack(t["observation.environment_state"])
act = np.stack(t["action"])
ep = np.asarray(t["episode_index"])
with open(f"{root}/meta/stats.json") as f:
    stats = json.load(f)
for k, x in [("observation.state", st), ("observation.environment_state", env), ("action", act)]:
    rng = x.max(0) - x.min(0)
    s = stats[k]
    smin, smax = np.array(s["min"]), np.array(s["max"])
    print(
        f"\n{k}: dims {x.shape[1]}, exactly-constant {np.sum(rng == 0)}, "
        f"range<1e-4: {np.sum(rng < 1e-4)}, stats min==max: {np.sum(smin == smax)}"
    )
    print(" range quantiles", np.quantile(rng, [0, 0.1, 0.5, 0.9, 1]).round(5))
    print(
        " std min",
        np.array(s["std"]).min(),
        "stats min/max match data:",
        np.allclose(smin, x.min(0)),
        np.allclose(smax, x.max(0)),
    )
    if k != "observation.environment_state":
        print(" per-dim range", rng.round(4))
e3 = env.reshape(len(env), 100, 3)
r3 = e3.max(0) - e3.min(0)
print("\nenv xyz range per axis (min over points, max over points):", r3.min(0), r3.max(0))
print("const z values unique:", np.unique(e3[:, :, 2]).size, "vs points", 100)
# action vs state: hold error and next-state diffs
print(
    "\n|action - state| mean per joint:",
    np.abs(act - st).mean(0).round(4),
    "overall",
    np.abs(act - st).mean(),
)
# action at t vs state at t+1
same = ep[1:] == ep[:-1]
print("|action_t - state_t+1| overall", np.abs(act[:-1][same] - st[1:][same]).mean())
print("|state_t+1 - state_t| overall", np.abs(st[1:][same] - st[:-1][same]).mean())
lens = np.bincount(ep)
print("episode lengths", lens.min(), lens.mean(), lens.max())
np.savez("outputs/diffusion_probe/demo_arrays.npz", st=st, env=env, act=act, ep=ep)
