"""Results of an experiment, read back from the units' own outputs (never from memory of the run):
`results.json` (one entry per evaluated run), `results.md` (mean ± std over seeds) and plots.
"""

from __future__ import annotations

import json
import re
import shutil
from collections import defaultdict
from pathlib import Path

import numpy as np

from lerobot_hop.experiment.config import ARMS, CONDITIONS, DEPTH_ARMS, ExperimentConfig, observation_of
from lerobot_hop.experiment.plan import Run, checkpoint

# lerobot-train logs "step:100 smpl:6K ep:29 epch:0.58 loss:0.279 ..." every log_freq steps; it
# prints steps >= 1000 rounded ("1K"), so a line's step is taken from its position instead.
LOSS = re.compile(r"\bstep:\S+ .*?\bloss:([0-9.eE+-]+)")


def loss_curve(log: Path, log_freq: int) -> list[tuple[int, float]]:
    """(step, training loss) pairs from a lerobot-train log."""
    if not log.exists():
        return []
    losses = [float(m.group(1)) for m in LOSS.finditer(log.read_text(errors="replace"))]
    return [((i + 1) * log_freq, loss) for i, loss in enumerate(losses)]


def collect(cfg: ExperimentConfig, runs: list[Run]) -> list[dict]:
    """One entry per finished evaluation: the `runs` list of results.json."""
    entries = []
    for run in runs:
        curve = loss_curve(run.train.log, cfg.bc.log_freq)
        for condition, unit in run.evals.items():
            info_path = unit.workdir / "eval_info.json"
            if not unit.done.exists() or not info_path.exists():
                continue
            overall = json.loads(info_path.read_text())["overall"]
            entries.append(
                {
                    "task": run.task,
                    "arm": run.arm,
                    "observation": run.observation,  # of the object: "pointcloud" or "depth" image
                    "num_demos": run.num_demos,
                    "seed": run.seed,
                    "condition": condition,
                    "success_rate": overall["pc_success"] / 100,
                    "n_episodes": overall["n_episodes"],
                    "avg_max_reward": overall["avg_max_reward"],
                    "avg_sum_reward": overall["avg_sum_reward"],
                    "train_steps": cfg.bc.steps,
                    "final_train_loss": curve[-1][1] if curve else None,
                    "eval_seed_start": cfg.eval.seed,
                    "checkpoint": str(checkpoint(run.train)),
                }
            )
    return entries


def summarise(entries: list[dict]) -> dict[tuple, dict]:
    """(task, arm, num_demos, condition) -> mean, std and count of success over seeds."""
    groups: dict[tuple, list[float]] = defaultdict(list)
    for e in entries:
        groups[(e["task"], e["arm"], e["num_demos"], e["condition"])].append(e["success_rate"])
    return {
        key: {"mean": float(np.mean(v)), "std": float(np.std(v)), "seeds": len(v)}
        for key, v in sorted(groups.items(), key=lambda kv: _row_order(*kv[0]))
    }


def _row_order(task: str, arm: str, num_demos: int, condition: str) -> tuple:
    return task, _arm_order(arm), num_demos, CONDITIONS.index(condition)


def _arm_order(arm: str) -> int:
    return ARMS.index(arm) if arm in ARMS else len(ARMS)


def markdown(cfg: ExperimentConfig, entries: list[dict]) -> str:
    summary = summarise(entries)
    lines = [
        f"# HOP BC experiment — scale `{cfg.scale}`",
        "",
        f"Success rate over {cfg.eval.n_episodes} evaluation episodes per run (seeds from {cfg.eval.seed}), "
        f"mean ± std over training seeds; every arm trains {cfg.bc.steps} steps at batch {cfg.bc.batch_size} "
        f"on the same demos."
        + (
            f" Diffusion: LeRobot's, down_dims {cfg.diffusion.down_dims}, "
            f"{cfg.diffusion.noise_scheduler_type} {cfg.diffusion.num_inference_steps} steps."
            if any(arm in runs.arms for runs in cfg.tasks for arm in ("diffusion", "diffusion_depth"))
            else ""
        )
        + (
            " Depth arms (observation `depth`) see the task's 128×128 depth image instead of the object "
            "point cloud: HOP's depth CNN (hop_depth_pretrained: the prior pretrained on the depth corpus), "
            "diffusion's ResNet-18 from scratch at {}×{}.".format(*cfg.diffusion.resize_shape)
            if any(arm in DEPTH_ARMS for runs in cfg.tasks for arm in runs.arms)
            else ""
        ),
        "",
        "Each cell: mean ± std over the seeds, with their number in brackets.",
        "",
        "| task | arm | observation | demos | " + " | ".join(CONDITIONS) + " |",
        "|---|---|---|---|" + "---|" * len(CONDITIONS),
    ]
    rows: dict[tuple, dict[str, str]] = defaultdict(dict)
    for (task, arm, demos, condition), s in summary.items():
        rows[(task, arm, demos)][condition] = f"{s['mean']:.0%} ± {s['std']:.0%} ({s['seeds']})"
    for (task, arm, demos), cells in rows.items():
        conditions = " | ".join(cells.get(c, "–") for c in CONDITIONS)
        lines.append(f"| {task} | {arm} | {observation_of(arm)} | {demos} | {conditions} |")
    return "\n".join(lines) + "\n"


def _nominal_points(summary: dict[tuple, dict], task: str, arm: str) -> list[tuple[int, dict]]:
    return sorted((k[2], v) for k, v in summary.items() if k[:2] == (task, arm) and k[3] == "nominal")


def _plot_success_vs_demos(ax, summary: dict[tuple, dict], task: str) -> None:
    demo_counts = sorted({k[2] for k in summary if k[0] == task})
    extent = max(demo_counts) - min(demo_counts) or max(demo_counts)
    spread = 0.02 * extent  # arms side by side
    drawn = [arm for arm in ARMS if _nominal_points(summary, task, arm)]
    for i, arm in enumerate(drawn):
        points = _nominal_points(summary, task, arm)
        if points:
            means = [p[1]["mean"] for p in points]
            stds = [p[1]["std"] for p in points]
            style = "--" if arm in DEPTH_ARMS else "-"
            x = [p[0] + (i - (len(drawn) - 1) / 2) * spread for p in points]
            seeds = "/".join(str(p[1]["seeds"]) for p in points)
            label = f"{arm} (seeds: {seeds})"
            ax.errorbar(x, means, yerr=stds, fmt=style, marker="o", capsize=4, label=label)
    ax.set_xticks(demo_counts)
    ax.set_xlim(min(demo_counts) - 0.15 * extent, max(demo_counts) + 0.15 * extent)
    ax.set(title=task, xlabel="demos", ylabel="success rate (nominal)", ylim=(-0.05, 1.05))
    ax.legend(fontsize=7)


def _plot_conditions(ax, summary: dict[tuple, dict], task: str) -> None:
    demos = max(k[2] for k in summary if k[0] == task)
    arms = [a for a in ARMS if any(k[:3] == (task, a, demos) for k in summary)]
    conditions = [c for c in CONDITIONS if any(k == (task, a, demos, c) for a in arms for k in summary)]
    width = 0.8 / len(conditions)
    for i, condition in enumerate(conditions):
        stats = [summary.get((task, a, demos, condition)) for a in arms]
        means = [s["mean"] if s else 0.0 for s in stats]
        stds = [s["std"] if s else 0.0 for s in stats]
        x = np.arange(len(arms)) + i * width
        ax.bar(x, means, width, yerr=stds, capsize=3, label=condition)
        for xi, mean, stat in zip(x, means, stats, strict=True):
            if stat:  # how many seeds the bar averages
                ax.text(xi, mean + 0.02, f"n={stat['seeds']}", ha="center", fontsize=6)
    ax.set_xticks(np.arange(len(arms)) + width * (len(conditions) - 1) / 2, arms, rotation=20, fontsize=8)
    ax.set(title=f"{task}, {demos} demos", ylabel="success rate", ylim=(0, 1.05))
    ax.legend(fontsize=8)


def plot(cfg: ExperimentConfig, entries: list[dict], runs: list[Run], out: Path) -> list[Path]:
    """success_vs_demos.png, conditions.png (per task) and loss_curves.png, from what exists so far."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    summary = summarise(entries)
    tasks = sorted({e["task"] for e in entries})
    written = []
    for name, draw in (("success_vs_demos", _plot_success_vs_demos), ("conditions", _plot_conditions)):
        if not tasks:
            break
        fig, axes = plt.subplots(1, len(tasks), figsize=(5 * len(tasks), 4), squeeze=False)
        for ax, task in zip(axes[0], tasks, strict=True):
            draw(ax, summary, task)
        fig.tight_layout()
        written.append(out / f"{name}.png")
        fig.savefig(written[-1], dpi=120)
        plt.close(fig)

    curves = [(run, loss_curve(run.train.log, cfg.bc.log_freq)) for run in runs]
    curves = [(run, curve) for run, curve in curves if curve]
    if curves:
        fig, ax = plt.subplots(figsize=(6, 4))
        tasks = sorted({run.task for run, _ in curves})
        styles = dict(zip(tasks, ("-", "--", ":", "-."), strict=False))
        labelled = set()
        for run, curve in curves:
            steps, losses = zip(*curve, strict=True)
            key = (run.arm, run.task)
            label = None if key in labelled else f"{run.arm}, {run.task}"
            labelled.add(key)
            ax.plot(steps, losses, styles.get(run.task, "-"), color=f"C{_arm_order(run.arm)}", alpha=0.7,
                    label=label)  # fmt: skip
        ax.set(xlabel="BC training step", ylabel="training loss (each policy's own)", yscale="log")
        ax.legend(fontsize=8)
        fig.tight_layout()
        written.append(out / "loss_curves.png")
        fig.savefig(written[-1], dpi=120)
        plt.close(fig)
    return written


def write_report(cfg: ExperimentConfig, runs: list[Run]) -> dict:
    out = cfg.output_dir
    out.mkdir(parents=True, exist_ok=True)
    entries = collect(cfg, runs)
    summary = summarise(entries)
    results = {
        "scale": cfg.scale,
        "runs": entries,
        "summary": [
            {
                "task": k[0],
                "arm": k[1],
                "observation": observation_of(k[1]),
                "num_demos": k[2],
                "condition": k[3],
                **v,
            }
            for k, v in summary.items()
        ],
    }
    (out / "results.json").write_text(json.dumps(results, indent=2))
    (out / "results.md").write_text(markdown(cfg, entries))
    written = [out / "results.json", out / "results.md", *plot(cfg, entries, runs, out)]
    if cfg.publish_dir is not None:
        cfg.publish_dir.mkdir(parents=True, exist_ok=True)
        for path in written:
            shutil.copy2(path, cfg.publish_dir / path.name)
    return results
