"""diffusion_depth's image features on demo frames: are they alive, and do they differ between frames?

    python encoder_features.py CHECKPOINT [CHECKPOINT ...] --dataset_root DEMOS

CHECKPOINT: a `pretrained_model` folder, or a lerobot-train `checkpoints/` folder (each step in it).
Frames 0, 40 and 80 of episodes 0, 3, 6, 9 and 12 go through the policy's own preprocessor and its
ResNet encoder (eval mode: centre crop). Prints the fraction of the encoder's ReLU outputs that are
zero, their standard deviation across the frames (mean over features), and the same spread for the
spatial-softmax keypoints. A spread of 0 means every frame gives the policy the same image feature.
"""

import argparse
from pathlib import Path

import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.policies.diffusion.modeling_diffusion import DiffusionPolicy
from lerobot.policies.factory import make_pre_post_processors


def models(path: Path) -> list[Path]:
    if (path / "config.json").exists():
        return [path]
    return [p / "pretrained_model" for p in sorted(path.iterdir()) if p.name.isdigit()]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("checkpoints", nargs="+", type=Path)
    parser.add_argument("--dataset_root", type=Path, required=True)
    args = parser.parse_args()
    dataset = LeRobotDataset(f"local/{args.dataset_root.name}", root=args.dataset_root)
    starts = [int(dataset.meta.episodes[e]["dataset_from_index"]) for e in range(0, 15, 3)]
    frames = [dataset[s + t] for s in starts for t in (0, 40, 80)]
    for run in (m for c in args.checkpoints for m in models(c)):
        policy = DiffusionPolicy.from_pretrained(run).eval()
        preprocessor, _ = make_pre_post_processors(policy.config, pretrained_path=str(run))
        encoder = policy.diffusion.rgb_encoder[0]
        features, keypoints = [], []
        with torch.no_grad():
            for item in frames:
                batch = {"observation.state": item["observation.state"][None],
                         "observation.image": item["observation.image"][None]}  # fmt: skip
                image = preprocessor(batch)["observation.image"]
                cropped = encoder.center_crop(encoder.resize(image))
                keypoints.append(encoder.pool(encoder.backbone(cropped)).flatten())
                features.append(encoder(image).flatten())
        f, k = torch.stack(features), torch.stack(keypoints)
        print(f"{run}: features zero {float((f == 0).float().mean()):.3f}, spread over frames "
              f"{float(f.std(0).mean()):.4f}; keypoints spread {float(k.std(0).mean()):.4f}")  # fmt: skip


if __name__ == "__main__":
    main()
