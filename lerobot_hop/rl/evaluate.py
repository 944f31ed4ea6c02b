"""Score a PPO run's last checkpoint, in its own action space, on its task under env overrides.

    hop-rl-evaluate --run_dir=RUN_DIR --output_dir=DIR [--episodes=8] [--seed=S] [-- --env.disturbance=true]

(= `python -m lerobot_hop.rl.evaluate`). The flags after `--` are `hop-rl` flags applied to the run's
own config. Writes DIR/eval.json (success, return, episodes). The deterministic mean-action episodes
are those of the run's periodic evaluation; EMA runs are scored through their smoothed action space,
which `lerobot-eval` would not apply. `compare` runs one of these per run and robustness condition.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from pathlib import Path

import draccus

from lerobot_hop.envs.configs import gym_id
from lerobot_hop.rl.checkpoints import RL_CONFIG, load_policy
from lerobot_hop.rl.config import RLConfig
from lerobot_hop.rl.env_stream import EnvStream, evaluate_policy
from lerobot_hop.rl.vec_env import make_vector_env

RESULT = "eval.json"


def split_overrides(argv: list[str]) -> tuple[list[str], list[str]]:
    """`[own flags] -- [flags passed on to hop-rl]` split at the first `--`."""
    if "--" not in argv:
        return argv, []
    cut = argv.index("--")
    return argv[:cut], argv[cut + 1 :]


def evaluate_run(run_dir: Path, overrides: list[str], episodes: int, seed: int) -> dict[str, float]:
    """The run's last checkpoint on its task with `overrides` (flags of `python -m lerobot_hop.rl`)."""
    with draccus.config_type("json"):
        cfg = draccus.parse(RLConfig, config_path=run_dir / RL_CONFIG, args=["--resume=true", *overrides])
    envs = make_vector_env(gym_id(cfg.env.type), cfg.env.gym_kwargs, cfg.eval_envs)
    try:
        policy, preprocessor, postprocessor = load_policy(
            cfg, str((run_dir / "checkpoints" / "last").resolve() / "pretrained_model")
        )
        ema_alpha = cfg.ema_alpha if cfg.action_space == "ema" else None
        stream = EnvStream(envs, preprocessor, postprocessor, policy, ema_alpha)
        return evaluate_policy(stream, policy, episodes, seed=seed)
    finally:
        envs.close()


@dataclass
class EvaluateConfig:
    """Flags after `--` are `hop-rl` flags applied to the run's config, e.g. `-- --env.disturbance=true`."""

    run_dir: Path  # a `hop-rl` run (its --output_dir), with checkpoints/last
    output_dir: Path  # eval.json is written here
    episodes: int = 8  # deterministic mean-action episodes
    seed: int = 2_000_000  # first episode's seed (apart from training's)

    def __post_init__(self) -> None:
        if self.episodes < 1:
            raise ValueError(f"episodes must be >= 1, got {self.episodes}")
        if not (Path(self.run_dir) / "checkpoints" / "last").exists():
            raise ValueError(f"run_dir={self.run_dir}: no checkpoints/last to evaluate")


def main(argv: list[str] | None = None) -> None:
    own, overrides = split_overrides(sys.argv[1:] if argv is None else argv)
    cfg = draccus.parse(EvaluateConfig, args=own)
    result = {"overrides": overrides, **evaluate_run(cfg.run_dir, overrides, cfg.episodes, cfg.seed)}
    cfg.output_dir.mkdir(parents=True, exist_ok=True)
    (cfg.output_dir / RESULT).write_text(json.dumps(result, indent=2))
    print(json.dumps(result))


if __name__ == "__main__":
    main()
