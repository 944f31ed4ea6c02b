"""Does a diffusion_depth checkpoint's action chunk change when its depth image is another episode's?

    python action_swap.py CHECKPOINT --dataset_root DEMOS [--frame 0]

For episodes i = 0..9 at `frame` (0: every episode starts from the same home pose, so only the image
tells them apart), predicts the 16-action chunk from episode i's state and image and from episode
i's state with episode i+1's image, from the same initial noise. Prints, in radians (mean over the
first 8 actions and all 23 joints' vector norm): the prediction's error against the demo, the change
the swap makes, and how far the two demos' actions differ.
"""

import argparse
from pathlib import Path

import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.policies.diffusion.modeling_diffusion import DiffusionPolicy
from lerobot.policies.factory import make_pre_post_processors


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("checkpoint", type=Path)
    parser.add_argument("--dataset_root", type=Path, required=True)
    parser.add_argument("--frame", type=int, default=0)
    args = parser.parse_args()
    policy = DiffusionPolicy.from_pretrained(args.checkpoint).eval()
    pre, post = make_pre_post_processors(policy.config, pretrained_path=str(args.checkpoint))
    fps = 20
    window = {"observation.state": [-1 / fps, 0], "observation.image": [-1 / fps, 0],
              "action": [i / fps for i in range(-1, 15)]}  # fmt: skip
    root = args.dataset_root
    dataset = LeRobotDataset(f"local/{root.name}", root=root, delta_timestamps=window)
    items = [dataset[int(dataset.meta.episodes[e]["dataset_from_index"]) + args.frame] for e in range(11)]

    def chunk(state: torch.Tensor, image: torch.Tensor) -> torch.Tensor:
        b = pre({"observation.state": state[None], "observation.image": image[None]})
        images = b["observation.image"][:, :, None]  # (B, n_obs_steps, cameras, C, H, W)
        batch = {"observation.state": b["observation.state"], "observation.images": images}
        noise = torch.randn(1, policy.config.horizon, 23, generator=torch.Generator().manual_seed(0))
        return post(policy.diffusion.generate_actions(batch, noise=noise))[0, :8]

    error, change, gap = [], [], []
    for i in range(10):
        own = chunk(items[i]["observation.state"], items[i]["observation.image"])
        swapped = chunk(items[i]["observation.state"], items[i + 1]["observation.image"])
        demo, other_demo = items[i]["action"][1:9], items[i + 1]["action"][1:9]
        error.append((own - demo).norm(dim=-1).mean())
        change.append((swapped - own).norm(dim=-1).mean())
        gap.append((other_demo - demo).norm(dim=-1).mean())
    print(
        f"frame {args.frame}: error vs demo {torch.stack(error).mean():.4f} rad; change when the image is "
        f"swapped {torch.stack(change).mean():.4f}; the two demos differ by {torch.stack(gap).mean():.4f}"
    )


if __name__ == "__main__":
    main()
