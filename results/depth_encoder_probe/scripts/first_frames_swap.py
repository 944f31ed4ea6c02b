"""Does a hop depth policy's action at an episode's start change when the images are another episode's?

    python first_frames_swap.py CHECKPOINT --dataset_root DEMOS [--frames 0 4 15]

For episodes i = 0..9 and each frame f, the policy sees frames 0..f of episode i (its whole history
so far) and predicts the action at f; then the same with episode i+1's images. Grasp & lift's
episodes start within ±0.02 rad of one pose, so there its first frames differ only in the image.
Prints, in radians (the 23 joints' vector norm, mean over episodes): the prediction's error against
the demo, the change the swap makes, and how far the two demos' actions at f differ.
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
    parser.add_argument("--frames", type=int, nargs="+", default=[0, 4, 15])
    args = parser.parse_args()
    policy = HOPPolicy.from_pretrained(args.checkpoint).eval()
    pre, post = make_pre_post_processors(policy.config, pretrained_path=str(args.checkpoint))
    key = policy.config.object_feature_key
    root = args.dataset_root
    dataset = LeRobotDataset(f"local/{root.name}", root=root)
    last = max(args.frames)
    episodes = []
    for e in range(11):
        start = int(dataset.meta.episodes[e]["dataset_from_index"])
        frames = [dataset[start + t] for t in range(last + 1)]
        episodes.append(
            {k: torch.stack([f[k] for f in frames]) for k in ("observation.state", key, "action")}
        )

    def action(state: torch.Tensor, observation: torch.Tensor) -> torch.Tensor:
        batch = pre({"observation.state": state, key: observation})  # (T, ...) as a batch of T frames
        window = {k: batch[k][None] for k in ("observation.state", key)}  # one window of T steps
        with torch.no_grad():
            return post(policy.predict_action_chunk(window)[:, -1])[0]

    print(f"{args.checkpoint} on {root.name}, object input {key}")
    for f in args.frames:
        error, change, gap = [], [], []
        for i in range(10):
            own, other = episodes[i], episodes[i + 1]
            predicted = action(own["observation.state"][: f + 1], own[key][: f + 1])
            swapped = action(own["observation.state"][: f + 1], other[key][: f + 1])
            error.append((predicted - own["action"][f]).norm())
            change.append((swapped - predicted).norm())
            gap.append((other["action"][f] - own["action"][f]).norm())
        print(
            f"  frame {f:2d}: error vs demo {torch.stack(error).mean():.4f} rad; change when the images"
            f" are swapped {torch.stack(change).mean():.4f}; the two demos differ by"
            f" {torch.stack(gap).mean():.4f}"
        )


if __name__ == "__main__":
    main()
