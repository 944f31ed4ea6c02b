"""HOP policy vs LeRobot's diffusion policy on CPU: inference latency and training throughput.

Both policies see the same synthetic data: 23-D joint state and action, a 100-point object cloud
(HOP: `observation.pointcloud` (100, 3); diffusion: flattened as `observation.environment_state` (300,),
since it refuses state-only input). Diffusion uses a CPU-sized UNet (down_dims 64/128/256; the default
is 266M parameters) with LeRobot's default DDPM sampler (100 denoising steps).

    .venv/bin/python benchmarks/policy.py                       # prints a table, then one JSON line
    .venv/bin/python benchmarks/policy.py --threads 1 --clock cpu  # on a busy shared machine

Measured:
- latency: `select_action` at batch 1 with a full 16-step history (HOP runs the model every call;
  diffusion runs it once per `n_action_steps` calls, so its chunk time is reported too);
- train (model): forward + backward + AdamW step on an in-memory batch, samples/s;
- train (reader + model): the same fed by LeRobotDataset + DataLoader (num_workers 0) from a dataset
  on disk with each policy's delta_timestamps, samples/s; once with LeRobot's reader and once with
  `lerobot_hop.policies.hop.fast_reader` (identical items, what `python -m lerobot_hop.policies.hop.train`
  uses).
"""

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.datasets import LeRobotDataset
from lerobot.datasets.factory import resolve_delta_timestamps
from lerobot.policies.diffusion.configuration_diffusion import DiffusionConfig
from lerobot.policies.diffusion.modeling_diffusion import DiffusionPolicy
from lerobot.policies.factory import make_pre_post_processors

from lerobot_hop.policies.hop import fast_reader
from lerobot_hop.policies.hop.configuration_hop import HOPConfig
from lerobot_hop.policies.hop.modeling_hop import HOPPolicy

STATE_DIM, N_POINTS, FPS = 23, 100, 20
# Wall clock by default; `--clock cpu` (process CPU time) is robust to other load on a shared machine
# when torch runs single-threaded (`--threads 1`).
CLOCK = [time.perf_counter]
DIFFUSION_DESCRIPTION = "n_obs_steps 2, horizon 16, n_action_steps 8, down_dims [64,128,256], DDPM 100 steps"


def features(policy: str) -> dict[str, dict]:
    obs = (
        {"observation.pointcloud": {"dtype": "float32", "shape": (N_POINTS, 3), "names": None}}
        if policy == "hop"
        else {"observation.environment_state": {"dtype": "float32", "shape": (3 * N_POINTS,), "names": None}}
    )
    vector = {"dtype": "float32", "shape": (STATE_DIM,), "names": None}
    return {"observation.state": vector, **obs, "action": vector}


def policy_features(policy: str) -> tuple[dict, dict]:
    inputs = {"observation.state": PolicyFeature(FeatureType.STATE, (STATE_DIM,))}
    if policy == "hop":
        inputs["observation.pointcloud"] = PolicyFeature(FeatureType.STATE, (N_POINTS, 3))
    else:
        inputs["observation.environment_state"] = PolicyFeature(FeatureType.ENV, (3 * N_POINTS,))
    return inputs, {"action": PolicyFeature(FeatureType.ACTION, (STATE_DIM,))}


def make_config(policy: str) -> HOPConfig | DiffusionConfig:
    if policy == "hop":
        config = HOPConfig(device="cpu")
    else:
        config = DiffusionConfig(
            device="cpu", n_obs_steps=2, horizon=16, n_action_steps=8, down_dims=(64, 128, 256)
        )
    config.input_features, config.output_features = policy_features(policy)
    return config


def make_policy(policy: str) -> HOPPolicy | DiffusionPolicy:
    torch.manual_seed(0)
    config = make_config(policy)
    return (HOPPolicy if policy == "hop" else DiffusionPolicy)(config)


def observation(policy: str, rng: torch.Generator) -> dict[str, torch.Tensor]:
    points = torch.rand(1, N_POINTS, 3, generator=rng)
    obs = {"observation.state": torch.rand(1, STATE_DIM, generator=rng) * 2 - 1}
    if policy == "hop":
        obs["observation.pointcloud"] = points
    else:
        obs["observation.environment_state"] = points.flatten(1)
    return obs


def percentiles_ms(samples: list[float]) -> dict[str, float]:
    q = statistics.quantiles(samples, n=20)
    return {"p50_ms": 1e3 * statistics.median(samples), "p95_ms": 1e3 * q[18]}


@torch.no_grad()
def latency(policy_name: str, calls: int) -> dict:
    policy = make_policy(policy_name).eval()
    rng = torch.Generator().manual_seed(0)
    policy.reset()
    for _ in range(16):  # fill the history (and, for diffusion, start a chunk cycle)
        policy.select_action(observation(policy_name, rng))
    per_call = []
    for _ in range(calls):
        obs = observation(policy_name, rng)
        start = CLOCK[0]()
        policy.select_action(obs)
        per_call.append(CLOCK[0]() - start)
    result = {"select_action": percentiles_ms(per_call)}
    if policy_name == "diffusion":  # one model call per n_action_steps select_action calls
        chunk = []
        for _ in range(max(5, calls // policy.config.n_action_steps)):
            start = CLOCK[0]()
            policy.predict_action_chunk(obs)
            chunk.append(CLOCK[0]() - start)
        result["action_chunk"] = percentiles_ms(chunk)
    return result


def random_train_batch(policy: HOPPolicy | DiffusionPolicy, batch_size: int) -> dict[str, torch.Tensor]:
    config = policy.config
    n_obs, n_act = len(config.observation_delta_indices), len(config.action_delta_indices)
    batch = {
        key: torch.rand(batch_size, n_obs, *ft.shape) * 2 - 1 for key, ft in config.input_features.items()
    }
    batch["action"] = torch.rand(batch_size, n_act, STATE_DIM) * 2 - 1
    batch["action_is_pad"] = torch.zeros(batch_size, n_act, dtype=torch.bool)
    return batch


def train_step(policy, optimizer, batch) -> None:
    loss, _ = policy.forward(batch)
    optimizer.zero_grad()
    loss.backward()
    torch.nn.utils.clip_grad_norm_(policy.parameters(), 0.25)
    optimizer.step()


def train_model_only(policy_name: str, batch_size: int, steps: int) -> float:
    policy = make_policy(policy_name).train()
    optimizer = torch.optim.AdamW(policy.parameters(), lr=1e-4)
    batch = random_train_batch(policy, batch_size)
    train_step(policy, optimizer, batch)  # warm-up
    start = CLOCK[0]()
    for _ in range(steps):
        train_step(policy, optimizer, batch)
    return steps * batch_size / (CLOCK[0]() - start)


def write_dataset(policy_name: str, root: Path, episodes: int = 8, length: int = 100) -> None:
    rng = np.random.default_rng(0)
    dataset = LeRobotDataset.create(
        repo_id=f"bench/{policy_name}", fps=FPS, features=features(policy_name), root=root, use_videos=False
    )
    for _ in range(episodes):
        joints = np.cumsum(rng.normal(scale=0.02, size=(length + 1, STATE_DIM)), axis=0).astype(np.float32)
        points = (rng.normal(scale=0.03, size=(N_POINTS, 3)) + np.array([0.6, 0.0, 0.1])).astype(np.float32)
        for t in range(length):
            obj = points if policy_name == "hop" else points.reshape(-1)
            key = "observation.pointcloud" if policy_name == "hop" else "observation.environment_state"
            dataset.add_frame(
                {"observation.state": joints[t], key: obj, "action": joints[t + 1], "task": "bench"}
            )
        dataset.save_episode()
    dataset.finalize()


def train_with_reader(policy_name: str, root: Path, batch_size: int, steps: int, fast: bool) -> float:
    if fast:
        fast_reader.enable()
    try:
        return _train_with_reader(policy_name, root, batch_size, steps)
    finally:
        fast_reader.disable()


def _train_with_reader(policy_name: str, root: Path, batch_size: int, steps: int) -> float:
    policy = make_policy(policy_name).train()
    meta = LeRobotDataset(f"bench/{policy_name}", root=root).meta
    delta = resolve_delta_timestamps(policy.config, meta)
    dataset = LeRobotDataset(meta.repo_id, root=root, delta_timestamps=delta)
    preprocessor, _ = make_pre_post_processors(policy.config, dataset_stats=meta.stats)
    loader = torch.utils.data.DataLoader(dataset, batch_size=batch_size, shuffle=True, num_workers=0)
    optimizer = torch.optim.AdamW(policy.parameters(), lr=1e-4)
    batches = iter(loader)
    train_step(policy, optimizer, preprocessor(next(batches)))  # warm-up
    start = CLOCK[0]()
    for _ in range(steps):
        train_step(policy, optimizer, preprocessor(next(batches)))
    return steps * batch_size / (CLOCK[0]() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--calls", type=int, default=200, help="select_action calls timed per policy")
    parser.add_argument("--batch-size", type=int, default=64)
    parser.add_argument("--train-steps", type=int, default=10)
    parser.add_argument("--threads", type=int, default=torch.get_num_threads())
    parser.add_argument("--clock", choices=("wall", "cpu"), default="wall")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    CLOCK[0] = time.perf_counter if args.clock == "wall" else time.process_time

    results: dict = {
        "machine": {"torch_threads": args.threads, "device": "cpu", "clock": args.clock},
        "diffusion_config": DIFFUSION_DESCRIPTION,
        "batch_size": args.batch_size,
    }
    with tempfile.TemporaryDirectory() as tmp:
        for name in ("hop", "diffusion"):
            root = Path(tmp) / name
            write_dataset(name, root)
            results[name] = {
                "params": sum(p.numel() for p in make_policy(name).parameters()),
                "latency": latency(name, args.calls),
                "train_model_samples_per_s": train_model_only(name, args.batch_size, args.train_steps),
                "train_reader_samples_per_s": train_with_reader(
                    name, root, args.batch_size, args.train_steps, fast=False
                ),
                "train_fast_reader_samples_per_s": train_with_reader(
                    name, root, args.batch_size, args.train_steps, fast=True
                ),
            }

    def ms(entry: dict) -> str:
        return f"{entry['p50_ms']:.2f} / {entry['p95_ms']:.2f}"

    rows = [
        ("parameters", lambda r: f"{r['params'] / 1e6:.2f} M"),
        ("select_action p50 / p95 (ms)", lambda r: ms(r["latency"]["select_action"])),
        (
            "model call per action chunk p50 / p95 (ms)",
            lambda r: (
                ms(r["latency"]["action_chunk"]) if "action_chunk" in r["latency"] else "= select_action"
            ),
        ),
        ("train, in-memory batch (samples/s)", lambda r: f"{r['train_model_samples_per_s']:.0f}"),
        ("train, LeRobotDataset reader (samples/s)", lambda r: f"{r['train_reader_samples_per_s']:.0f}"),
        (
            "train, same + hop fast_reader (samples/s)",
            lambda r: f"{r['train_fast_reader_samples_per_s']:.0f}",
        ),
    ]
    setup = f"CPU, {args.threads} threads, {args.clock} clock, batch {args.batch_size}"
    print(f"| metric ({setup}) | hop | diffusion |")
    print("|---|---|---|")
    for label, cell in rows:
        print(f"| {label} | {cell(results['hop'])} | {cell(results['diffusion'])} |")
    print(f"diffusion: {results['diffusion_config']}")
    print(json.dumps(results))


if __name__ == "__main__":
    main()
