"""Speed of the PPO loop (collection + update) beside the raw vectorised env rate, in one run.

.venv/bin/python benchmarks/rl.py [--env-type hop_grasp_lift] [--num-envs 2] [--rollouts 4]
    [--horizon 32] [--minibatch-size 64] [--policy-path DIR] [--device cpu] [--json FILE]

Loop steps/s counts env steps over the wall time of whole rollouts and updates, split into env
stepping (inside `envs.step`, including the subprocess round trip), the actor and the bookkeeping
around it (preprocessing, history, sampling), and the PPO update. The raw rate then replays the very
same joint targets open loop on the same subprocess envs, so both see the same motions and contacts.
Without --policy-path the actor is HOP's network freshly initialised (same size as the prior).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from lerobot.envs.configs import EnvConfig

from lerobot_hop.envs.configs import gym_id
from lerobot_hop.rl.checkpoints import load_policy
from lerobot_hop.rl.config import PPOConfig, RLConfig
from lerobot_hop.rl.train import PPOTrainer
from lerobot_hop.rl.vec_env import make_vector_env


class RecordingEnvs:
    """Passes everything to the vector env and keeps every action given to `step`."""

    def __init__(self, envs):
        self.envs = envs
        self.actions: list[np.ndarray] = []

    def step(self, action: np.ndarray):
        self.actions.append(action.copy())
        return self.envs.step(action)

    def __getattr__(self, name: str):
        return getattr(self.envs, name)


def measure(args: argparse.Namespace) -> dict:
    env_cfg = EnvConfig.get_choice_class(args.env_type)()
    cfg = RLConfig(
        env=env_cfg,
        init="prior" if args.policy_path else "scratch",
        policy_path=args.policy_path,
        num_envs=args.num_envs,
        device=args.device,
        output_dir=Path(tempfile.mkdtemp(prefix="bench_rl_")),
        ppo=PPOConfig(horizon=args.horizon, minibatch_size=args.minibatch_size, critic_warmup_steps=0),
    )
    torch.manual_seed(0)
    envs = RecordingEnvs(make_vector_env(gym_id(args.env_type), env_cfg.gym_kwargs, args.num_envs))
    eval_envs = make_vector_env(gym_id(args.env_type), env_cfg.gym_kwargs, 1)
    try:
        trainer = PPOTrainer(cfg, envs, eval_envs, *load_policy(cfg, args.policy_path))
        trainer.train_epoch()  # warm-up: first allocations, lazy scene compiles
        rows = [trainer.train_epoch() for _ in range(args.rollouts)]
        replay = envs.actions[-args.rollouts * args.horizon :]
        envs.reset(seed=0)
        start = time.perf_counter()
        for action in replay:
            envs.envs.step(action)
        raw_seconds = time.perf_counter() - start
    finally:
        envs.close()
        eval_envs.close()
    steps = args.rollouts * args.horizon * args.num_envs
    split = {key: sum(row[key] for row in rows) for key in ("env_s", "actor_s", "update_s")}
    loop_seconds = sum(split.values())
    raw_sps = steps / raw_seconds
    return {
        "env_type": args.env_type,
        "num_envs": args.num_envs,
        "horizon": args.horizon,
        "minibatch_size": args.minibatch_size,
        "device": args.device,
        "torch_threads": torch.get_num_threads(),
        "env_steps": steps,
        "loop_steps_per_s": steps / loop_seconds,
        "raw_env_steps_per_s": raw_sps,
        "loop_fraction_of_raw": steps / loop_seconds / raw_sps,
        **{f"{key}_share": value / loop_seconds for key, value in split.items()},
        "update_samples_per_s": steps / split["update_s"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--env-type", default="hop_grasp_lift")
    parser.add_argument("--num-envs", type=int, default=2)
    parser.add_argument("--rollouts", type=int, default=4)
    parser.add_argument("--horizon", type=int, default=32)
    parser.add_argument("--minibatch-size", type=int, default=64)
    parser.add_argument("--policy-path", default=None)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    result = measure(args)
    width = max(map(len, result))
    for key, value in result.items():
        print(f"{key:<{width}}  {value:.3f}" if isinstance(value, float) else f"{key:<{width}}  {value}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
