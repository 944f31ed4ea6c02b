"""`python -m lerobot_hop.rl [--config_path=lerobot_hop/rl/configs/cpu.yaml] [--flags]`: PPO finetuning."""

import draccus

from lerobot_hop.rl.config import RLConfig
from lerobot_hop.rl.train import run


def main() -> None:
    run(draccus.parse(RLConfig))


if __name__ == "__main__":
    main()
