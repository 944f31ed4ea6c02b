"""How much a policy's action prediction relies on the object: its training loss on windows of a
dataset, with each window's own object observation and with another window's in its place.

HOP's claim is that pretraining on hand-object interaction gives a prior that knows where the object
is. A ratio near 1 says the policy predicts the next action from the proprioceptive history alone
(a 16-step context of joint positions nearly fixes the next one along a smooth trajectory), so its
object encoder has little to pass on to finetuning; a hand-only prior (object masked) is exactly 1,
the probe's own check. Any LeRobot policy is probed the same way: its object observation is every
input but the proprio state (hop: its `object_feature_key`; diffusion and ACT: the flattened point
cloud or the depth image), and its loss is its own training loss (L1 for hop and ACT, the denoising
loss for diffusion, its noise drawn from one seed for both passes). Windows are drawn once (seeded)
and shared by the two passes; the object is swapped by a fixed permutation of the batch, so windows
keep their own proprio history and targets.

    .venv/bin/python benchmarks/object_reliance.py --grid cpu --json results/bench/object_reliance_cpu.json
    .venv/bin/python benchmarks/object_reliance.py results/priors/hop=CORPUS/dataset CHECKPOINT=DEMOS

`--grid SCALE` probes what that grid's ledger keeps and its `outputs/` still holds the data of: each
released prior on its corpus, and each run's kept (selected) checkpoint on its own demos
(`--arms` to probe some arms only).
"""

import argparse
import json
import sys
from pathlib import Path

import torch
from lerobot.configs import PreTrainedConfig
from lerobot.datasets.factory import resolve_delta_timestamps
from lerobot.datasets.lerobot_dataset import LeRobotDataset, LeRobotDatasetMetadata
from lerobot.policies.factory import get_policy_class, make_pre_post_processors
from lerobot.utils.constants import OBS_STATE

import lerobot_hop.policies.hop  # noqa: F401  (registers the hop policy type)
from lerobot_hop.experiment.__main__ import parse
from lerobot_hop.experiment.ledger import environment
from lerobot_hop.experiment.plan import build_plan, ledger_of


def reliance(checkpoint: Path, root: Path, windows: int, seed: int) -> dict:
    """The loss of `checkpoint` on `windows` random windows of the dataset at `root`, with each
    window's own object observation and with a permuted batch's."""
    config = PreTrainedConfig.from_pretrained(checkpoint)
    policy = get_policy_class(config.type).from_pretrained(checkpoint).eval()
    preprocessor, _ = make_pre_post_processors(config, pretrained_path=str(checkpoint))
    meta = LeRobotDatasetMetadata(f"local/{root.name}", root=root)
    dataset = LeRobotDataset(meta.repo_id, root=root, delta_timestamps=resolve_delta_timestamps(config, meta))
    generator = torch.Generator().manual_seed(seed)
    items = [dataset[i] for i in torch.randint(len(dataset), (windows,), generator=generator).tolist()]
    batch = preprocessor(
        {k: torch.stack([it[k] for it in items]) for k, v in items[0].items() if torch.is_tensor(v)}
    )
    keys = [config.object_feature_key] if config.type == "hop" else object_inputs(config)
    order = torch.randperm(windows, generator=generator)
    swapped = {**batch, **{key: batch[key][order] for key in keys}}
    losses = []
    with torch.no_grad():
        for b in (batch, swapped):
            torch.manual_seed(seed)  # diffusion draws its noise and timesteps: the same for both passes
            losses.append(policy.forward(b)[0].item())
    own, other = losses
    return {"checkpoint": str(checkpoint), "dataset": str(root), "policy": config.type, "object": keys,
            "windows": windows, "own_object_loss": own, "other_object_loss": other,
            "ratio": other / own}  # fmt: skip


def object_inputs(config: PreTrainedConfig) -> list[str]:
    """A baseline's object observation: every input feature but the proprio state."""
    keys = [k for k in config.input_features if k != OBS_STATE]
    if not keys:
        raise SystemExit(f"{config.type!r} policy, inputs {list(config.input_features)}: no object to swap")
    return keys


def grid_pairs(scale: str, arms: set[str] | None = None) -> list[tuple[Path, Path]]:
    """(checkpoint, dataset root) of a grid's released priors and kept run checkpoints (of `arms`,
    or every arm) whose data is still in its `outputs/`."""
    cfg = parse([f"--scale={scale}"])
    units, runs = build_plan(cfg)
    ledger = ledger_of(cfg, units, runs)
    pairs = []
    if arms is None:  # a prior's training unit reads its corpus's dataset
        for unit in units:
            result = ledger.results.get(unit.workdir)
            if result is not None and "prior" in result.cell and ledger.has(unit):
                pairs.append((ledger.kept_checkpoint(result), unit.needs[0].workdir / "dataset"))
    for run in runs:
        if (arms is not None and run.arm not in arms) or run.select is None or not ledger.has(run.select):
            continue
        demos = next(u for u in run.train.needs if u.name.startswith("demos"))
        pairs.append((ledger.kept_checkpoint(ledger.results[run.select.workdir]), demos.workdir))
    return [(c, d) for c, d in pairs if c.exists() and (d / "meta" / "info.json").exists()]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("pairs", nargs="*", help="CHECKPOINT=DATASET_ROOT")
    parser.add_argument("--grid", help="probe this experiment scale's priors and kept run checkpoints")
    parser.add_argument("--arms", nargs="+", help="with --grid: these arms' runs only (no priors)")
    parser.add_argument("--windows", type=int, default=512)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    torch.manual_seed(args.seed)
    pairs = grid_pairs(args.grid, set(args.arms) if args.arms else None) if args.grid else []
    for pair in args.pairs:
        checkpoint, _, root = pair.partition("=")
        if not root:
            raise SystemExit(f"{pair!r}: give CHECKPOINT=DATASET_ROOT")
        pairs.append((Path(checkpoint), Path(root)))
    if not pairs:
        raise SystemExit("nothing to probe: give CHECKPOINT=DATASET_ROOT pairs or --grid")
    rows = [reliance(checkpoint, root, args.windows, args.seed) for checkpoint, root in pairs]
    print(f"{'checkpoint':<64} {'policy':>9} {'own loss':>9} {'other loss':>10} {'ratio':>6}")
    for r in rows:
        label = r["checkpoint"][-64:]
        own, other = r["own_object_loss"], r["other_object_loss"]
        print(f"{label:<64} {r['policy']:>9} {own:9.4f} {other:10.4f} {r['ratio']:6.2f}")
    report = {"environment": environment(str(torch.get_num_threads())), "seed": args.seed, "rows": rows}
    print(json.dumps(report))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=2))


if __name__ == "__main__":
    sys.exit(main())
