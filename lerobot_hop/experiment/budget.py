"""Each arm's grid budget, from its calibration curve, by one rule for every arm (written down in
docs/experiments.md#budgets before any grid run):

    python -m lerobot_hop.experiment.budget [--calibration=...calibration.yaml] [--out=results/calibration]

The calibration scale trains one seed of every arm long on 50 grasp & lift demos and scores every
1000-step checkpoint on the validation episodes. The validation success is smoothed over each
checkpoint and its two neighbours (10 episodes per checkpoint are noisy: ±30 points); an arm's budget
is the first checkpoint step whose smoothed success is within `TOLERANCE` of that arm's best smoothed
success, never below `MIN_STEPS`. An arm whose best comes at its last checkpoint is still rising: its
budget is its whole calibration run, flagged. A baseline also has a curve on the anchor's task (open
cabinet, `--anchor`): its budget is the larger of the two the rule gives, so that a task which needs
more steps than grasp & lift does not cut it below its plateau there. Writes budgets.json and the
curves, success vs training steps and vs training core-seconds (calibration.png), from the ledger
alone.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from pathlib import Path

import draccus
import numpy as np

from lerobot_hop.experiment.config import CONFIGS_DIR, ExperimentConfig
from lerobot_hop.experiment.ledger import core_seconds
from lerobot_hop.experiment.plan import Run, build_plan, ledger_of

TOLERANCE = 0.10  # of success rate: one validation episode in ten
MIN_STEPS = 2000
WINDOW = 3  # checkpoints averaged: each one and its neighbours


def smoothed(successes: list[float], window: int = WINDOW) -> list[float]:
    """The mean over each checkpoint and its neighbours (fewer at the ends)."""
    half = window // 2
    return [float(np.mean(successes[max(0, i - half) : i + half + 1])) for i in range(len(successes))]


def first_near_best(steps: list[int], curve: list[float]) -> int:
    """The first checkpoint step whose smoothed success is within `TOLERANCE` of the curve's best."""
    best = max(curve)
    # "within TOLERANCE" includes exactly TOLERANCE (success rates come in tenths: ties are common)
    return next(step for step, value in zip(steps, curve, strict=True) if value >= best - TOLERANCE - 1e-9)


def budget_from_curve(steps: list[int], successes: list[float]) -> tuple[int, bool]:
    """(the budget, whether the curve was still rising at its end) by the rule above."""
    curve = smoothed(successes)
    rising = curve.index(max(curve)) == len(curve) - 1 and curve[-1] > curve[0]
    return (steps[-1] if rising else max(first_near_best(steps, curve), MIN_STEPS)), rising


def needs_more_steps(steps: list[int], successes: list[float]) -> bool:
    """Whether a run's budget was too short by the same rule: only its last checkpoint comes within
    `TOLERANCE` of its best smoothed success, so it was still climbing when training stopped."""
    return first_near_best(steps, smoothed(successes)) == steps[-1]


def budget_over_curves(found: list[tuple[list[int], list[float]]]) -> tuple[int, bool]:
    """An arm's budget from its curves on several tasks: the largest, flagged if that one was rising."""
    return max(budget_from_curve(steps, successes) for steps, successes in found)


@dataclass
class BudgetConfig:
    calibration: Path = CONFIGS_DIR / "calibration.yaml"  # the calibration scale's config
    anchor: Path | None = CONFIGS_DIR / "anchor.yaml"  # the baselines' curves on a second task
    out: Path = Path("results/calibration")


@dataclass
class Curve:
    run: Run
    steps: list[int]
    successes: list[float]
    core_seconds_per_step: float | None
    validation_seconds: float | None  # one checkpoint's validation, mean
    test_seconds: float | None  # the nominal test

    def run_core_minutes(self, budget: int, save_freq: int = 1000) -> float | None:
        """One grid run of this arm at `budget`: training, a validation per checkpoint, the test."""
        if None in (self.core_seconds_per_step, self.validation_seconds, self.test_seconds):
            return None
        seconds = budget * self.core_seconds_per_step + budget // save_freq * self.validation_seconds
        return (seconds + self.test_seconds) / 60


def curves(cfg: ExperimentConfig) -> list[Curve]:
    """Every calibration run's recorded validation curve."""
    units, runs = build_plan(cfg)
    ledger = ledger_of(cfg, units, runs)
    found = []
    for run in runs:
        scores = {step: ledger.record(unit) for step, unit in run.validations.items()}
        scores = {step: r["success_rate"] for step, r in sorted(scores.items()) if r is not None}
        if not scores:
            continue
        per_step = ledger.core_seconds_per_step(run.train)
        validations = [r for r in map(ledger.record, run.validations.values()) if r and r.get("seconds")]
        validation_seconds = np.mean([core_seconds(r) for r in validations]) if validations else None
        test = ledger.record(run.evals["nominal"]) if "nominal" in run.evals else None
        test_seconds = core_seconds(test) if test else None
        curve = Curve(run, list(scores), list(scores.values()), per_step, validation_seconds, test_seconds)
        found.append(curve)
    return found


def plot(found: list[Curve], anchored: list[Curve], out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (by_step, by_time, anchor) = plt.subplots(1, 3, figsize=(17, 4.5))
    color = {arm: f"C{i}" for i, arm in enumerate(dict.fromkeys(c.run.arm for c in found + anchored))}
    for ax, c, x in (
        *((by_step, c, c.steps) for c in found),
        *((by_time, c, [s * (c.core_seconds_per_step or np.nan) / 3600 for s in c.steps]) for c in found),
        *((anchor, c, c.steps) for c in anchored),
    ):
        ax.plot(x, c.successes, "o", color=color[c.run.arm], alpha=0.35, markersize=4)
        ax.plot(x, smoothed(c.successes), "-", color=color[c.run.arm], label=c.run.arm)
    by_step.set(
        xlabel="training step", ylabel="validation success (10 episodes; line: smoothed)", ylim=(-0.05, 1.05)
    )
    by_time.set(xlabel="training core-hours (this machine)", ylim=(-0.05, 1.05))
    anchor.set(xlabel="training step", ylim=(-0.05, 1.05))
    for ax, curves_of, name in ((by_step, found, "calibration"), (anchor, anchored, "anchor")):
        run = curves_of[0].run if curves_of else None
        if run is None:
            ax.set_title(f"{name}: none yet")
            continue
        ax.set_title(f"{name}: {run.task}, {run.num_demos} demos, seed {run.seed}")
        ax.legend(fontsize=8)
    fig.tight_layout()
    path = out / "calibration.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    args = draccus.parse(BudgetConfig, args=sys.argv[1:] if argv is None else argv)
    cfg = draccus.parse(ExperimentConfig, config_path=args.calibration, args=[])
    found = curves(cfg)
    if not found:
        raise SystemExit(f"no validation records of {args.calibration} in {cfg.ledger_dir}")
    anchored = []
    if args.anchor:
        anchored = curves(draccus.parse(ExperimentConfig, config_path=args.anchor, args=[]))
    args.out.mkdir(parents=True, exist_ok=True)
    budgets = {}
    for c in found:
        others = [a for a in anchored if a.run.arm == c.run.arm]
        budget, rising = budget_over_curves([(x.steps, x.successes) for x in (c, *others)])
        budgets[c.run.arm] = {
            "budget_steps": budget,
            "still_rising": rising,
            "calibration_budget_steps": budget_from_curve(c.steps, c.successes)[0],
            "steps": c.steps,
            "validation_success": c.successes,
            "smoothed": smoothed(c.successes),
            "core_seconds_per_step": c.core_seconds_per_step,
            "validation_core_seconds": c.validation_seconds,
            "test_core_seconds": c.test_seconds,
            "run_core_minutes_at_budget": c.run_core_minutes(budget),
            "anchor": [
                {
                    "task": a.run.task,
                    "steps": a.steps,
                    "validation_success": a.successes,
                    "smoothed": smoothed(a.successes),
                    "budget_steps": budget_from_curve(a.steps, a.successes)[0],
                }
                for a in others
            ],
        }
        anchor_text = "".join(f"; {a['task']} {a['budget_steps']}" for a in budgets[c.run.arm]["anchor"])
        flag = " (still rising: the whole run)" if rising else ""
        cost = c.run_core_minutes(budget)
        cost_text = "" if cost is None else f", one grid run {cost:.0f} core-min"
        print(f"{c.run.arm:22s} budget {budget:6d} steps{flag}{cost_text}{anchor_text}; curve {c.successes}")
    rule = {"tolerance": TOLERANCE, "min_steps": MIN_STEPS, "window": WINDOW, "doc": __doc__}
    (args.out / "budgets.json").write_text(json.dumps({"rule": rule, "arms": budgets}, indent=2))
    print(f"wrote {args.out / 'budgets.json'} and {plot(found, anchored, args.out)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
