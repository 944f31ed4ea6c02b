"""Does a hop depth policy's object token say where the object is? A linear (ridge) probe.

    python where_probe.py CHECKPOINT [CHECKPOINT ...] --dataset_root DEMOS [--every 10]

Every `every`-th frame of the demos: the object token (the policy's depth encoder on the normalised
image) against the object's centre (the mean of the frame's object point cloud, which the depth demos
also record). A ridge regression is fitted on 80 % of the episodes and scored on the other 20 %: R²
and mean error of the centre (cm). Rows for the same encoder at its initialisation and for the raw
image area-averaged to 16×16 say what a token could carry.
"""

import argparse
import json
from pathlib import Path

import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.policies.factory import make_pre_post_processors

from lerobot_hop.policies.hop.modeling_hop import HOPPolicy, HOPTransformer

IMAGE = "observation.image"


def ridge_score(x: torch.Tensor, y: torch.Tensor, train: torch.Tensor, alpha: float = 1e-3) -> dict:
    """Fit y ~ x on the `train` rows (standardised x, ridge `alpha`), score the rest."""
    mean, std = x[train].mean(0), x[train].std(0) + 1e-6
    x = torch.cat([(x - mean) / std, torch.ones(len(x), 1)], dim=1).double()
    y = y.double()
    a = x[train]
    weights = torch.linalg.solve(a.T @ a + alpha * len(a) * torch.eye(a.shape[1]), a.T @ y[train])
    test = ~train
    predicted = x[test] @ weights
    residual = ((predicted - y[test]) ** 2).sum(0)
    total = ((y[test] - y[test].mean(0)) ** 2).sum(0)
    return {
        "r2": float((1 - residual / total).mean()),
        "error_cm": float((predicted - y[test]).norm(dim=1).mean() * 100),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("checkpoints", type=Path, nargs="+")
    parser.add_argument("--dataset_root", type=Path, required=True)
    parser.add_argument("--every", type=int, default=10)
    args = parser.parse_args()
    root = args.dataset_root
    dataset = LeRobotDataset(f"local/{root.name}", root=root)
    items = [dataset[i] for i in range(0, len(dataset), args.every)]
    images = torch.stack([it[IMAGE] for it in items])
    centres = torch.stack([it["observation.pointcloud"].mean(0) for it in items])
    episodes = torch.tensor([int(it["episode_index"]) for it in items])
    train = episodes % 5 != 0
    rows = [
        {
            "encoder": "raw image, 16x16",
            **ridge_score(torch.nn.functional.adaptive_avg_pool2d(images, 16).flatten(1), centres, train),
        }
    ]
    for checkpoint in args.checkpoints:
        policy = HOPPolicy.from_pretrained(checkpoint).eval()
        preprocessor, _ = make_pre_post_processors(policy.config, pretrained_path=str(checkpoint))
        normalised = preprocessor({IMAGE: images})[IMAGE]
        torch.manual_seed(0)
        untrained = HOPTransformer(policy.config).object_encoder.eval()
        with torch.no_grad():
            for name, encoder in (
                (str(checkpoint), policy.model.object_encoder),
                ("  same encoder at init", untrained),
            ):
                tokens = torch.cat([encoder(chunk) for chunk in normalised.split(256)])
                rows.append({"encoder": name, **ridge_score(tokens, centres, train)})
    print(f"{len(items)} frames of {root} ({int(train.sum())} fit, {int((~train).sum())} scored)")
    for row in rows:
        print(f"{row['encoder'][-70:]:>70}  R² {row['r2']:6.3f}  error {row['error_cm']:5.1f} cm")
    print(json.dumps({"dataset": str(root), "every": args.every, "rows": rows}))


if __name__ == "__main__":
    main()
