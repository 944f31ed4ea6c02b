"""How much a depth CNN's output varies across frames, relative to its size: prior vs initialisation.

    python token_spread.py PRIOR --dataset_root DEMOS [--every 20]

Every `every`-th demo frame, fed as the policy sees it; prints the input pixels' spread across frames
against their level, then for the prior's depth encoder and for fresh ones (mean and spatial-softmax
pooling, the prior's widths) the norm of the per-feature std across frames over the norm of the mean
feature, for the pooled map and the token.
"""

import argparse
from pathlib import Path

import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.policies.factory import make_pre_post_processors

from lerobot_hop.policies.hop.modeling_hop import DepthEncoder, HOPPolicy

IMAGE = "observation.image"


def relative_spread(features: torch.Tensor) -> float:
    return float(features.std(0).norm() / features.mean(0).norm())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("prior", type=Path)
    parser.add_argument("--dataset_root", type=Path, required=True)
    parser.add_argument("--every", type=int, default=20)
    args = parser.parse_args()
    dataset = LeRobotDataset(f"local/{args.dataset_root.name}", root=args.dataset_root)
    images = torch.stack([dataset[i][IMAGE] for i in range(0, len(dataset), args.every)])
    policy = HOPPolicy.from_pretrained(args.prior).eval()
    preprocessor, _ = make_pre_post_processors(policy.config, pretrained_path=str(args.prior))
    x = preprocessor({IMAGE: images})[IMAGE]
    print(
        f"{len(x)} frames: pixel spread across frames {float(x.std(0).mean()):.4f},"
        f" level {float(x.abs().mean()):.4f}"
    )
    config = policy.config
    torch.manual_seed(0)
    encoders = {"prior": policy.model.object_encoder}
    for pooling in ("mean", "spatial_softmax"):
        encoders[f"init, {pooling}"] = DepthEncoder(
            x.shape[1],
            config.depth_channels,
            config.dim_model,
            config.depth_downsample,
            pooling,
            tuple(x.shape[-2:]),
        ).eval()
    with torch.no_grad():
        for name, encoder in encoders.items():
            pooled = encoder.pool(
                encoder.conv(encoder.downsample(x.contiguous(memory_format=torch.channels_last)))
            )
            print(
                f"{name:>22}: pooled {relative_spread(pooled):.4f}, token {relative_spread(encoder(x)):.4f}"
            )


if __name__ == "__main__":
    main()
