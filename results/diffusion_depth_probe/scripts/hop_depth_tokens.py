"""How much a hop depth policy's object token varies with its depth image, against its proprio token.

    python hop_depth_tokens.py CHECKPOINT --dataset_root DEMOS

Frames 0, 40 and 80 of episodes 0, 3, 6, 9 and 12: the depth image's pixel spread across the frames,
and the spread (std across frames, mean over features) and size (mean |x|) of the depth CNN's pooled
conv features, of the object token it makes, and of the proprio token.
"""

import argparse
from pathlib import Path

import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.policies.factory import make_pre_post_processors

from lerobot_hop.policies.hop.modeling_hop import HOPPolicy


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("checkpoint", type=Path)
    parser.add_argument("--dataset_root", type=Path, required=True)
    args = parser.parse_args()
    policy = HOPPolicy.from_pretrained(args.checkpoint).eval()
    preprocessor, _ = make_pre_post_processors(policy.config, pretrained_path=str(args.checkpoint))
    root = args.dataset_root
    dataset = LeRobotDataset(f"local/{root.name}", root=root)
    starts = [int(dataset.meta.episodes[e]["dataset_from_index"]) for e in range(0, 15, 3)]
    items = [dataset[s + t] for s in starts for t in (0, 40, 80)]
    images = torch.stack([it["observation.image"] for it in items])
    states = torch.stack([it["observation.state"] for it in items])
    encoder = policy.model.object_encoder
    with torch.no_grad():
        pooled = encoder.conv(encoder.downsample(images)).mean(dim=(-2, -1))
        tokens = encoder(images)
        proprio = policy.model.proprio_proj(preprocessor({"observation.state": states})["observation.state"])
    print(f"{args.checkpoint}: pixel spread {float(images.std(0).mean()):.4f}")
    for name, x in (("pooled conv features", pooled), ("object tokens", tokens), ("proprio tokens", proprio)):
        print(f"  {name}: spread {float(x.std(0).mean()):.4f}, size {float(x.abs().mean()):.4f}")


if __name__ == "__main__":
    main()
