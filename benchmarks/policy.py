"""HOP speed: the training path on each LeRobot, the data path, closed-loop select_action, batched eval.

- train: samples/s for the default hop config on a 16-step dataset on disk, for each LeRobot venv
  (`--venvs`; by default `.venv` and `.venv-lerobot-0.6` where they exist): plain `lerobot-train`
  (LeRobot's reader) and the project's training path `python -m lerobot_hop.policies.hop.train`
  (LeRobot's lerobot-train with the batched window reader where that LeRobot has a public way in);
  and the project's path on the first venv's LeRobot with docs/upstream/training_dataset_hook.patch
  applied to a temporary copy of it. Fresh processes, rounds interleaved; samples/s = batch /
  (data_s + prep_s + updt_s) as lerobot-train logs them (the median over its log windows after the
  first), so it is wall time: run it on an idle machine.
- loader: windows/s of the training data path alone (DataLoader over the dataset as lerobot-train
  builds it, with LeRobot's EpisodeAwareSampler), LeRobot's reader vs WindowedDataset.
- select_action: ms per call at batch 1 with a full history; the path before the incremental
  select_action (re-encode the left-padded 16-step window every call) beside today's, bf16 beside it.
- eval: 600-step episodes/min of `lerobot-eval --env.type=hop_grasp_lift --eval.batch_size=N`
  (N = 1 and 2; lerobot-eval films its first 10 episodes, included). Not in `--quick`.
- `--depth`: the train rows for the depth prior's config (`object_observation=depth`, a 128x128 8-bit
  PNG depth frame per step).

    .venv/bin/python benchmarks/policy.py --quick --json outputs/bench_policy.json
    .venv/bin/python benchmarks/policy.py --depth --quick
    .venv/bin/python benchmarks/policy.py --device cuda --venvs .venv
"""

import argparse
import json
import os
import re
import shutil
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
from packaging.version import Version

from lerobot_hop.constants import CONTROL_FPS
from lerobot_hop.datasets.export import depth_frame
from lerobot_hop.policies.hop import fast_reader
from lerobot_hop.policies.hop.configuration_hop import HOPConfig
from lerobot_hop.policies.hop.modeling_hop import HOPPolicy, PointNetEncoder

STATE_DIM, N_POINTS = 23, 100
REPO_ID = "bench/hop"
DEPTH_SIZE = 128
ROOT = Path(__file__).resolve().parents[1]
HOOK_PATCH = ROOT / "docs" / "upstream" / "training_dataset_hook.patch"
DEFAULT_VENVS = (ROOT / ".venv", ROOT / ".venv-lerobot-0.6")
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
    dataset = LeRobotDataset.create(REPO_ID, CONTROL_FPS, features=features, root=root, use_videos=False)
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
    """The PointNet forward before it pooled ahead of its last bias/ELU (equal outputs)."""
    return self.mlp(points).amax(dim=-2)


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
def lerobot_version(python: Path, pythonpath: str | None = None) -> str:
    env = {**os.environ, **({"PYTHONPATH": pythonpath} if pythonpath else {})}
    command = [str(python), "-c", "import lerobot; print(lerobot.__version__)"]
    return subprocess.run(command, capture_output=True, text=True, env=env, check=True).stdout.strip()


def hooked_lerobot(venv: Path, tmp: Path) -> Path:
    """A copy of `venv`'s LeRobot with the proposed training-dataset hook applied; returns its src dir."""
    python = venv / "bin" / "python"
    command = [str(python), "-c", "import lerobot, os; print(os.path.dirname(lerobot.__file__))"]
    package = Path(subprocess.run(command, capture_output=True, text=True, check=True).stdout.strip())
    src = tmp / "hooked" / "src"
    shutil.copytree(package, src / "lerobot", ignore=shutil.ignore_patterns("__pycache__"))
    subprocess.run(["patch", "-p1", "-s", "-i", str(HOOK_PATCH)], cwd=src.parent, check=True)
    return src


TRAINERS = {"lerobot-train": "lerobot.scripts.lerobot_train", "hop train": "lerobot_hop.policies.hop.train"}


def train_samples_per_s(python: Path, trainer: str, spec: dict, pythonpath: str | None) -> list[float]:
    """Samples/s of each lerobot-train log window after the first, for one fresh training process."""
    output_dir = Path(spec["tmp"]) / f"out_{time.monotonic_ns()}"
    command = [
        str(python), "-m", TRAINERS[trainer],
        "--policy.type=hop", f"--dataset.repo_id={REPO_ID}", f"--dataset.root={spec['root']}",
        f"--policy.device={spec['device']}", "--policy.push_to_hub=false",
        f"--batch_size={spec['batch_size']}", f"--steps={spec['steps']}", "--save_checkpoint=false",
        "--num_workers=0", "--env_eval_freq=0", f"--log_freq={spec['log_freq']}",
        f"--output_dir={output_dir}", *spec["extra"],
    ]  # fmt: skip
    if Version(lerobot_version(python, pythonpath)) >= Version("0.7"):
        command.append("--trackio.enable=false")  # 0.7 tracks runs by default (0.6's wandb is off)
    env = {**os.environ, "OMP_NUM_THREADS": str(spec["threads"]), "HF_HUB_OFFLINE": "1"}
    if pythonpath:
        env["PYTHONPATH"] = pythonpath
    result = subprocess.run(command, capture_output=True, text=True, env=env)
    log = result.stdout + result.stderr
    if result.returncode != 0:
        raise RuntimeError(f"training with {python} failed:\n{log[-4000:]}")
    if pythonpath and "hop fast reader: batched windows" not in log:
        raise RuntimeError("the hooked LeRobot did not hand its dataset to HOPConfig.wrap_training_dataset")
    rates = []
    for line in log.splitlines():
        if " loss:" not in line or " updt_s:" not in line:
            continue
        meters = dict(re.findall(r"(\w+):([\d.]+)(?=\s|$)", line))
        seconds = sum(float(meters.get(key, 0.0)) for key in ("data_s", "prep_s", "updt_s"))
        rates.append(spec["batch_size"] / seconds)
    return rates[1:]


def bench_train(spec: dict, venvs: list[Path], rounds: int) -> dict[str, dict]:
    """Median samples/s per (LeRobot, trainer), and for the first venv's LeRobot with the hook."""
    runs = {}
    for venv in venvs:
        python = venv / "bin" / "python"
        for trainer in TRAINERS:
            runs[f"LeRobot {lerobot_version(python)}, {trainer}"] = (python, trainer, None)
    first = venvs[0] / "bin" / "python"
    hooked = str(hooked_lerobot(venvs[0], Path(spec["tmp"])))
    runs[f"LeRobot {lerobot_version(first, hooked)} + training-dataset hook, hop train"] = (
        first,
        "hop train",
        hooked,
    )
    rates: dict[str, list[float]] = {name: [] for name in runs}
    for _ in range(rounds):
        for name, (python, trainer, pythonpath) in runs.items():
            rates[name] += train_samples_per_s(python, trainer, spec, pythonpath)
    return {name: {"samples_per_s": statistics.median(r), "windows": len(r)} for name, r in rates.items()}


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


def reencoding_select_action(policy: HOPPolicy, history: deque, obs: dict) -> torch.Tensor:
    """select_action before it kept each step's tokens: re-encode the left-padded, masked window."""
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
    """Per-call times of the re-encoding and the incremental select_action (interleaved, same inputs)."""
    policy = hop_policy(device)
    rng = torch.Generator().manual_seed(0)
    history: deque = deque(maxlen=policy.config.n_obs_steps)
    times: dict[str, list[float]] = {"re-encoding": [], "incremental": [], "incremental_bf16": []}
    max_diff = {"incremental": 0.0, "incremental_bf16": 0.0}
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
            ("re-encoding", lambda o=obs: reencoding_select_action(policy, history, o)),
            ("incremental", lambda o=obs: policy.select_action(o)),
            ("incremental_bf16", lambda o=obs: bf16_policy.select_action(o)),
        ):
            with bf16 if name == "incremental_bf16" else torch.autocast(device, enabled=False):
                sync()
                start = CLOCK[0]()
                actions[name] = call()
                sync()
                if i >= 16:
                    times[name].append(CLOCK[0]() - start)
        for name in max_diff:
            max_diff[name] = max(
                max_diff[name], (actions[name].float() - actions["re-encoding"]).abs().max().item()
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
    parser.add_argument("--quick", action="store_true", help="short runs, no eval (~3 min)")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--batch-size", type=int, default=64)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument(
        "--venvs", type=Path, nargs="+", default=None, help="LeRobot venvs for the train rows"
    )
    parser.add_argument("--json", type=Path, default=None, help="also write the results here")
    parser.add_argument("--depth", action="store_true", help="only the train rows, for the depth prior")
    args = parser.parse_args()
    venvs = args.venvs or [venv for venv in DEFAULT_VENVS if (venv / "bin" / "python").exists()]
    torch.set_num_threads(args.threads)
    CLOCK[0] = time.process_time if args.device == "cpu" else time.perf_counter
    steps, rounds, calls = (60, 1, 100) if args.quick else (120, 2, 300)
    extra = ["--policy.object_observation=depth"] if args.depth else []

    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        root = tmp / "dataset"
        write_dataset(root, depth=args.depth)
        spec = {
            "root": str(root), "tmp": tmp_name, "device": args.device, "batch_size": args.batch_size,
            "steps": steps, "log_freq": 10, "threads": args.threads, "extra": extra,
        }  # fmt: skip
        with stage("train"):
            train = bench_train(spec, venvs, rounds)
        loader, latency, eval_rate = {}, {}, {}
        if not args.depth:
            with stage("loader"):
                config = hop_policy("cpu").config
                loader = {
                    name: loader_windows_per_s(root, config, args.batch_size, windowed, min_s=2.0)
                    for name, windowed in (("LeRobot's reader", False), ("WindowedDataset", True))
                }
            with stage("select_action"):
                latency = bench_select_action(args.device, calls)
            if not args.quick:  # each lerobot-eval call costs ~20 s of start-up
                with stage("eval"):
                    save_policy(tmp / "policy", root, args.device)
                    eval_rate = {n: episodes_per_min(tmp / "policy", n, args.device, tmp) for n in (1, 2)}

    reference = next(iter(train.values()))["samples_per_s"]
    results = {
        "machine": {"device": args.device, "torch_threads": args.threads, "quick": args.quick},
        "batch_size": args.batch_size,
        "object_observation": "depth" if args.depth else "pointcloud",
        "train": train,
        "loader_windows_per_s": loader,
        "select_action": latency,
        "eval_episodes_per_min": {f"batch_size_{n}": rate for n, rate in eval_rate.items()},
    }
    setup = f"{args.device}, {args.threads} thread(s), batch {args.batch_size}"
    print(f"| training path, {results['object_observation']} ({setup}) | samples/s | × first row |")
    print("|---|---|---|")
    for name, row in train.items():
        print(f"| {name} | {row['samples_per_s']:.0f} | {row['samples_per_s'] / reference:.2f} |")
    if loader:
        lerobot_rate = loader["LeRobot's reader"]
        print("\n| data path alone | windows/s | × LeRobot's |\n|---|---|---|")
        for name, rate in loader.items():
            print(f"| {name} | {rate:.0f} | {rate / lerobot_rate:.1f} |")
    if latency:
        print(
            "\n| select_action, batch 1 | p50 ms | p95 ms | max |action - re-encoding| |\n|---|---|---|---|"
        )
        for name in ("re-encoding", "incremental", "incremental_bf16"):
            diff = "" if name == "re-encoding" else f"{latency['max_abs_diff'][name]:.1e}"
            print(f"| {name} | {latency[name]['p50_ms']:.2f} | {latency[name]['p95_ms']:.2f} | {diff} |")
    if eval_rate:
        rates = ", ".join(f"batch_size {n}: {rate:.1f} episodes/min" for n, rate in eval_rate.items())
        print(f"\nlerobot-eval hop_grasp_lift (600-step episodes): {rates}")
    print(json.dumps(results))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
