"""`lerobot-train` with HOP's column-cached window reader: same flags, same checkpoints.

    python -m lerobot_hop.policies.hop.train --policy.type=hop --dataset.repo_id=... --dataset.root=...

See `fast_reader` for why (the stock reader, not the model, limits HOP training on a CPU).
"""

from lerobot.scripts import lerobot_train

from lerobot_hop.policies.hop import fast_reader


def main() -> None:
    fast_reader.enable()
    lerobot_train.main()


if __name__ == "__main__":
    main()
