"""HOP speed: training inside lerobot-train, closed-loop select_action, the data path, batched eval.

Every figure comes with today's path (commit 34bb1a3, before issue 11) measured in the same run:

- train: samples/s of whole lerobot-train steps (data + preprocessor + update_policy, timed between
  update_policy calls) for the default hop config on a 16-step dataset on disk, each path in a fresh
  process, interleaved. Today's path is `python -m lerobot_hop.policies.hop.train` as it was: LeRobot's
  per-item reader with the column-cached `DatasetReader._query_hf_dataset`, the PointNet as
  `mlp(points).amax(-2)`, fp32, glibc's default malloc. The intermediate rows add one change each,
  ending at today's `python -m lerobot_hop.policies.hop.train` defaults (bf16 training where the
  device has bf16 units).
- loader: windows/s of the training data path alone (DataLoader over the dataset as lerobot-train
  builds it, with LeRobot's EpisodeAwareSampler), today's reader vs `fast_reader.WindowedDataset`.
- select_action: ms per call at batch 1 with a full history; today's re-encodes the padded 16-step
  window every call, now each step's tokens are kept. bf16 (autocast, not the default: it changes
  actions) is shown beside it.
- eval: 600-step episodes/min of `lerobot-eval --env.type=hop_grasp_lift --eval.batch_size=N`
  (N = 1 and 2; lerobot-eval renders its first 10 episodes to video, included). Not in `--quick`.
- `--depth`: instead, training samples/s of the depth prior's config (`object_observation=depth`,
  a 128x128 8-bit PNG depth frame per step) before the depth changes (LeRobot's reader, which the
  column reader left image datasets to; the CNN at full resolution, contiguous layout) and with each
  change added.

    .venv/bin/python benchmarks/policy.py --quick --json outputs/bench_policy.json   # < 2 min
    .venv/bin/python benchmarks/policy.py --depth --json outputs/bench_policy_depth.json
    .venv/bin/python benchmarks/policy.py --device cuda

On a shared machine run torch on one thread (the default) with the process CPU clock (the default on
CPU): ratios of paths measured side by side are what carries over.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections import deque
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import torch
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.datasets import EpisodeAwareSampler, LeRobotDataset
from lerobot.datasets.factory import resolve_delta_timestamps
from lerobot.policies.factory import make_pre_post_processors

from lerobot_hop.datasets.export import depth_frame
from lerobot_hop.policies.hop import fast_reader
from lerobot_hop.policies.hop.configuration_hop import HOPConfig
from lerobot_hop.policies.hop.modeling_hop import DepthEncoder, HOPPolicy, PointNetEncoder

STATE_DIM, N_POINTS, FPS = 23, 100, 20
REPO_ID = "bench/hop"
BASELINE = "34bb1a3"
# Cumulative changes from today's training path to the new one:
# name: (PointNet forward, window reader, glibc keeps freed memory, --policy.train_precision)
TRAIN_PATHS = {
    "today": ("plain", "legacy", False, "fp32"),
    "+ PointNet pools before its last bias/ELU": ("new", "legacy", False, "fp32"),
    "+ batched WindowedDataset": ("new", "windowed", False, "fp32"),
    "+ glibc keeps freed memory": ("new", "windowed", True, "fp32"),
    "new: + bf16 training autocast": ("new", "windowed", True, "auto"),
}
# The depth prior's training path: name: (window reader, --policy.depth_downsample, channels-last CNN)
DEPTH_PATHS = {
    "depth before: LeRobot's PNG reader, full-resolution CNN": ("lerobot", 1, False),
    "+ decoded uint8 image cache (WindowedDataset)": ("windowed", 1, False),
    "+ channels-last convolutions": ("windowed", 1, True),
    "depth now: + 2x area downsampling": ("windowed", 2, True),
}
DEPTH_SIZE = 128
CLOCK = [time.perf_counter]


def write_dataset(root: Path, episodes: int = 8, length: int = 100, depth: bool = False) -> None:
    """A random hop dataset; with `depth`, also a 128x128 depth frame per step (as the depth corpus)."""
    rng = np.random.default_rng(0)
    vector = {"dtype": "float32", "shape": (STATE_DIM,), "names": None}
    features = {
        "observation.state": vector,
        "observation.pointcloud": {"dtype": "float32", "shape": (N_POINTS, 3), "names": None},
        "action": vector,
    }
    if depth:
        shape, names = (DEPTH_SIZE, DEPTH_SIZE, 1), ["height", "width", "channels"]
        features["observation.image"] = {"dtype": "image", "shape": shape, "names": names}
    dataset = LeRobotDataset.create(repo_id=REPO_ID, fps=FPS, features=features, root=root, use_videos=False)
    for _ in range(episodes):
        joints = np.cumsum(rng.normal(scale=0.02, size=(length + 1, STATE_DIM)), axis=0).astype(np.float32)
        points = (rng.normal(scale=0.03, size=(N_POINTS, 3)) + np.array([0.6, 0.0, 0.1])).astype(np.float32)
        for t in range(length):
            frame = {"observation.state": joints[t], "observation.pointcloud": points}
            frame["action"] = joints[t + 1]
            if depth:  # a smooth random surface, so PNG compresses it as it does a rendered scene
                surface = rng.normal(size=(8, 8)).repeat(DEPTH_SIZE // 8, 0).repeat(DEPTH_SIZE // 8, 1)
                frame["observation.image"] = depth_frame(np.clip(128 + 20 * surface, 0, 255).astype(np.uint8))
            dataset.add_frame(frame | {"task": "bench"})
        dataset.save_episode()
    dataset.finalize()


def plain_pointnet(self: PointNetEncoder, points: torch.Tensor) -> torch.Tensor:
    """Today's PointNet forward."""
    return self.mlp(points).amax(dim=-2)


def contiguous_depth_cnn(self: DepthEncoder, images: torch.Tensor) -> torch.Tensor:
    """The depth CNN's forward in torch's default (contiguous NCHW) layout."""
    lead = images.shape[:-3]
    features = self.conv(self.downsample(images.flatten(0, -4))).mean(dim=(-2, -1))
    return self.proj(features).unflatten(0, lead)


def install_legacy_reader() -> None:
    """Today's reader: LeRobot's per-item path, its window queries served from column tensors."""
    from lerobot.datasets.dataset_reader import DatasetReader

    def query(self: DatasetReader, query_indices: dict[str, list[int]]) -> dict:
        if getattr(self, "_bench_columns", None) is None:
            table = self.hf_dataset.data
            self._bench_columns = {key: fast_reader.column_tensor(table, key) for key in self.delta_indices}
        rows = self._absolute_to_relative_idx
        return {
            key: self._bench_columns[key][idx if rows is None else [rows[i] for i in idx]]
            for key, idx in query_indices.items()
        }

    DatasetReader._query_hf_dataset = query


@contextmanager
def stage(name: str):
    """Log a benchmark stage's wall time to stderr."""
    start = time.perf_counter()
    yield
    print(f"[{name}: {time.perf_counter() - start:.0f} s]", file=sys.stderr)


def percentiles_ms(samples: list[float]) -> dict[str, float]:
    return {
        "p50_ms": 1e3 * statistics.median(samples),
        "p95_ms": 1e3 * statistics.quantiles(samples, n=20)[18],
    }


# ---------------------------------------------------------------------------------------------- train
def train_worker(spec: dict) -> None:
    """Run lerobot-train in this process with one path's changes; print the step times as JSON."""
    from lerobot.scripts import lerobot_train

    from lerobot_hop.policies.hop import train as hop_train

    torch.set_num_threads(spec["threads"])
    CLOCK[0] = time.process_time if spec["clock"] == "cpu" else time.perf_counter
    extra = []
    if spec["path"] in DEPTH_PATHS:
        reader, downsample, channels_last = DEPTH_PATHS[spec["path"]]
        pointnet, keep_memory, precision = "new", True, "auto"
        extra = ["--policy.object_observation=depth", f"--policy.depth_downsample={downsample}"]
        if not channels_last:
            DepthEncoder.forward = contiguous_depth_cnn
    else:
        pointnet, reader, keep_memory, precision = TRAIN_PATHS[spec["path"]]
    if pointnet == "plain":
        PointNetEncoder.forward = plain_pointnet
    if reader == "legacy":
        install_legacy_reader()
    elif reader == "windowed":
        fast_reader.install()
    if keep_memory:
        assert hop_train.keep_freed_memory()
    stamps: list[float] = []
    update_policy = lerobot_train.update_policy

    def timed_update(*args, **kwargs):
        if spec["device"] == "cuda":
            torch.cuda.synchronize()
        stamps.append(CLOCK[0]())
        return update_policy(*args, **kwargs)

    lerobot_train.update_policy = timed_update
    sys.argv = [
        "lerobot-train",
        "--policy.type=hop",
        f"--dataset.repo_id={REPO_ID}",
        f"--dataset.root={spec['root']}",
        f"--policy.device={spec['device']}",
        f"--policy.train_precision={precision}",
        "--policy.push_to_hub=false",
        f"--batch_size={spec['batch_size']}",
        f"--steps={spec['steps'] + 1}",
        "--save_checkpoint=false",
        "--num_workers=0",
        "--env_eval_freq=0",
        "--log_freq=100000",
        "--wandb.enable=false",
        f"--output_dir={spec['output_dir']}",
        *extra,
    ]
    lerobot_train.train()
    steps = np.diff(stamps)[spec["warmup"] :]
    print("BENCH_RESULT " + json.dumps({"step_s": steps.tolist()}))


def run_train_path(name: str, spec: dict) -> list[float]:
    spec = {**spec, "path": name, "output_dir": str(Path(spec["tmp"]) / f"out_{time.monotonic_ns()}")}
    env = {**os.environ, "OMP_NUM_THREADS": str(spec["threads"])}
    result = subprocess.run(
        [sys.executable, __file__, "--train-worker", json.dumps(spec)],
        capture_output=True,
        text=True,
        env=env,
    )
    lines = [line for line in result.stdout.splitlines() if line.startswith("BENCH_RESULT ")]
    if result.returncode != 0 or not lines:
        raise RuntimeError(f"train path {name!r} failed:\n{result.stderr[-4000:]}")
    return json.loads(lines[-1].removeprefix("BENCH_RESULT "))["step_s"]


def bench_train(spec: dict, paths: list[str], rounds: int) -> dict[str, float]:
    """samples/s per path: median step time over interleaved rounds of fresh processes."""
    steps: dict[str, list[float]] = {name: [] for name in paths}
    for _ in range(rounds):
        for name in paths:
            steps[name] += run_train_path(name, spec)
    return {name: spec["batch_size"] / statistics.median(times) for name, times in steps.items()}


# --------------------------------------------------------------------------------------------- loader
def loader_windows_per_s(
    root: Path, config: HOPConfig, batch_size: int, windowed: bool, min_s: float
) -> float:
    """Windows/s of a DataLoader over the dataset (batch_size, LeRobot's EpisodeAwareSampler)."""
    meta = LeRobotDataset(REPO_ID, root=root).meta
    dataset = LeRobotDataset(REPO_ID, root=root, delta_timestamps=resolve_delta_timestamps(config, meta))
    source = fast_reader.WindowedDataset(dataset) if windowed else dataset
    sampler = EpisodeAwareSampler(
        meta.episodes["dataset_from_index"], meta.episodes["dataset_to_index"], shuffle=True, seed=0
    )
    loader = torch.utils.data.DataLoader(source, batch_size=batch_size, sampler=sampler)
    windows, start = 0, CLOCK[0]()
    while CLOCK[0]() - start < min_s:
        for batch in loader:
            windows += len(batch["index"])
            if CLOCK[0]() - start >= min_s:
                break
    return windows / (CLOCK[0]() - start)


@contextmanager
def legacy_reader():
    from lerobot.datasets.dataset_reader import DatasetReader

    original = DatasetReader._query_hf_dataset
    install_legacy_reader()
    try:
        yield
    finally:
        DatasetReader._query_hf_dataset = original


# ------------------------------------------------------------------------------------- select_action
def hop_policy(device: str) -> HOPPolicy:
    torch.manual_seed(0)
    config = HOPConfig(device=device)
    config.input_features = {
        "observation.state": PolicyFeature(FeatureType.STATE, (STATE_DIM,)),
        "observation.pointcloud": PolicyFeature(FeatureType.STATE, (N_POINTS, 3)),
    }
    config.output_features = {"action": PolicyFeature(FeatureType.ACTION, (STATE_DIM,))}
    return HOPPolicy(config).to(device).eval()


def today_select_action(policy: HOPPolicy, history: deque, obs: dict) -> torch.Tensor:
    """select_action as of 34bb1a3: re-encode the left-padded, masked window every call."""
    history.append(obs)
    n_pad = policy.config.n_obs_steps - len(history)
    window = {
        key: torch.stack([history[0][key]] * n_pad + [step[key] for step in history], dim=1) for key in obs
    }
    is_pad = torch.zeros(
        1, policy.config.n_obs_steps, dtype=torch.bool, device=window["observation.state"].device
    )
    is_pad[:, :n_pad] = True
    forward = PointNetEncoder.forward
    PointNetEncoder.forward = plain_pointnet
    try:
        pred, _ = policy.model(window["observation.state"], window["observation.pointcloud"], is_pad=is_pad)
    finally:
        PointNetEncoder.forward = forward
    return pred[:, -1]


@torch.no_grad()
def bench_select_action(device: str, calls: int) -> dict:
    """Per-call times of today's and the new select_action (interleaved, same observations)."""
    policy = hop_policy(device)
    rng = torch.Generator().manual_seed(0)
    history: deque = deque(maxlen=policy.config.n_obs_steps)
    times: dict[str, list[float]] = {"today": [], "new": [], "new_bf16": []}
    max_diff = {"new": 0.0, "new_bf16": 0.0}
    bf16 = torch.autocast(device, dtype=torch.bfloat16)
    bf16_policy = hop_policy(device)
    sync = torch.cuda.synchronize if device == "cuda" else (lambda: None)
    for i in range(calls + 16):  # the first 16 fill the history
        obs = {
            "observation.state": (torch.rand(1, STATE_DIM, generator=rng) * 2 - 1).to(device),
            "observation.pointcloud": (torch.rand(1, N_POINTS, 3, generator=rng) * 0.1 + 0.5).to(device),
        }
        actions = {}
        for name, call in (
            ("today", lambda o=obs: today_select_action(policy, history, o)),
            ("new", lambda o=obs: policy.select_action(o)),
            ("new_bf16", lambda o=obs: bf16_policy.select_action(o)),
        ):
            with bf16 if name == "new_bf16" else torch.autocast(device, enabled=False):
                sync()
                start = CLOCK[0]()
                actions[name] = call()
                sync()
                if i >= 16:
                    times[name].append(CLOCK[0]() - start)
        for name in max_diff:
            max_diff[name] = max(
                max_diff[name], (actions[name].float() - actions["today"]).abs().max().item()
            )
    return {name: percentiles_ms(samples) for name, samples in times.items()} | {"max_abs_diff": max_diff}


# ----------------------------------------------------------------------------------------------- eval
def save_policy(directory: Path, root: Path, device: str) -> None:
    policy = hop_policy(device)
    meta = LeRobotDataset(REPO_ID, root=root).meta
    preprocessor, postprocessor = make_pre_post_processors(policy.config, dataset_stats=meta.stats)
    for part in (policy, preprocessor, postprocessor):
        part.save_pretrained(directory)


def episodes_per_min(policy_dir: Path, n_envs: int, device: str, tmp: Path) -> float:
    """Full (600-step) episodes per minute of lerobot-eval with `n_envs` batched envs."""
    output_dir = tmp / f"eval_{n_envs}_{time.monotonic_ns()}"
    command = [
        str(Path(sys.executable).with_name("lerobot-eval")),
        f"--policy.path={policy_dir}",
        f"--policy.device={device}",
        "--env.type=hop_grasp_lift",
        f"--eval.n_episodes={2 * n_envs}",
        f"--eval.batch_size={n_envs}",
        f"--output_dir={output_dir}",
    ]
    # lerobot-eval renders its first 10 episodes to video: offscreen, included in the rate.
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    result = subprocess.run(command, capture_output=True, text=True, env=env)
    if result.returncode != 0:
        raise RuntimeError(f"lerobot-eval --eval.batch_size={n_envs} failed:\n{result.stderr[-4000:]}")
    overall = json.loads((output_dir / "eval_info.json").read_text())["overall"]
    return 60 * overall["n_episodes"] / overall["eval_s"]


# ----------------------------------------------------------------------------------------------- main
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="today vs new, short runs, no eval (< 2 min)")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--batch-size", type=int, default=64)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument(
        "--clock", choices=("wall", "cpu"), default=None, help="default: cpu on CPU, else wall"
    )
    parser.add_argument("--json", type=Path, default=None, help="also write the results here")
    parser.add_argument("--depth", action="store_true", help="only the depth prior's training paths")
    parser.add_argument("--train-worker", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.train_worker:
        return train_worker(json.loads(args.train_worker))
    clock = args.clock or ("cpu" if args.device == "cpu" else "wall")
    CLOCK[0] = time.process_time if clock == "cpu" else time.perf_counter
    torch.set_num_threads(args.threads)
    paths = [next(iter(TRAIN_PATHS)), list(TRAIN_PATHS)[-1]] if args.quick else list(TRAIN_PATHS)
    steps, rounds, calls = (8, 1, 100) if args.quick else (15, 2, 300)
    if args.depth:
        return bench_depth(args, clock, steps, rounds)

    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        root = tmp / "dataset"
        write_dataset(root)
        spec = {
            "root": str(root), "tmp": tmp_name, "device": args.device, "batch_size": args.batch_size,
            "steps": steps, "warmup": 2, "threads": args.threads, "clock": clock,
        }  # fmt: skip
        with stage("train"):
            train = bench_train(spec, paths, rounds)
        with stage("loader"):
            config = hop_policy("cpu").config
            with legacy_reader():
                loader_today = loader_windows_per_s(root, config, args.batch_size, False, min_s=1.0)
            loader_new = loader_windows_per_s(root, config, args.batch_size, True, min_s=1.0)
        with stage("select_action"):
            latency = bench_select_action(args.device, calls)
        eval_rate = {}
        if not args.quick:  # each lerobot-eval call costs ~20 s of start-up
            with stage("eval"):
                save_policy(tmp / "policy", root, args.device)
                eval_rate = {n: episodes_per_min(tmp / "policy", n, args.device, tmp) for n in (1, 2)}

    today, new = train["today"], train[paths[-1]]
    results = {
        "machine": machine(args, clock),
        "baseline_commit": BASELINE,
        "batch_size": args.batch_size,
        "train_samples_per_s": train,
        "train_speedup": new / today,
        "loader_windows_per_s": loader_new,
        "loader_windows_per_s_today": loader_today,
        "select_action": latency,
        "select_action_ms_p50": latency["new"]["p50_ms"],
        "select_action_speedup": latency["today"]["p50_ms"] / latency["new"]["p50_ms"],
        "eval_episodes_per_min": {f"batch_size_{n}": rate for n, rate in eval_rate.items()},
    }
    setup = f"{args.device}, {args.threads} thread(s), {clock} clock, batch {args.batch_size}"
    print(f"| training path ({setup}) | samples/s | × today |")
    print("|---|---|---|")
    for name, rate in train.items():
        print(f"| {name} | {rate:.0f} | {rate / today:.2f} |")
    print("\n| data path alone | windows/s | × today |\n|---|---|---|")
    print(f"| today's reader | {loader_today:.0f} | 1.00 |")
    print(f"| WindowedDataset | {loader_new:.0f} | {loader_new / loader_today:.1f} |")
    print("\n| select_action, batch 1 | p50 ms | p95 ms | max |action - today's| |\n|---|---|---|---|")
    for name in ("today", "new", "new_bf16"):
        diff = "" if name == "today" else f"{latency['max_abs_diff'][name]:.1e}"
        print(f"| {name} | {latency[name]['p50_ms']:.2f} | {latency[name]['p95_ms']:.2f} | {diff} |")
    if eval_rate:
        rates = ", ".join(f"batch_size {n}: {rate:.1f} episodes/min" for n, rate in eval_rate.items())
        print(f"\nlerobot-eval hop_grasp_lift (600-step episodes): {rates}")
    emit(results, args.json)


def machine(args: argparse.Namespace, clock: str) -> dict:
    return {"device": args.device, "torch_threads": args.threads, "clock": clock, "quick": args.quick}


def emit(results: dict, path: Path | None) -> None:
    """Print the results as one JSON line, and write them to `path` when given."""
    print(json.dumps(results))
    if path:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(results, indent=2))


def bench_depth(args: argparse.Namespace, clock: str, steps: int, rounds: int) -> None:
    """Training samples/s of the depth prior's config, before the depth changes and with each one."""
    with tempfile.TemporaryDirectory() as tmp_name:
        root = Path(tmp_name) / "dataset"
        write_dataset(root, depth=True)
        spec = {
            "root": str(root), "tmp": tmp_name, "device": args.device, "batch_size": args.batch_size,
            "steps": steps, "warmup": 2, "threads": args.threads, "clock": clock,
        }  # fmt: skip
        with stage("depth train"):
            train = bench_train(spec, list(DEPTH_PATHS), rounds)
    before, now = train[next(iter(DEPTH_PATHS))], train[list(DEPTH_PATHS)[-1]]
    results = {
        "machine": machine(args, clock),
        "batch_size": args.batch_size,
        "depth_train_samples_per_s": train,
        "depth_train_speedup": now / before,
    }
    setup = f"{args.device}, {args.threads} thread(s), {clock} clock, batch {args.batch_size}"
    print(f"| depth prior training path ({setup}) | samples/s | × before |\n|---|---|---|")
    for name, rate in train.items():
        print(f"| {name} | {rate:.1f} | {rate / before:.2f} |")
    emit(results, args.json)


if __name__ == "__main__":
    main()
