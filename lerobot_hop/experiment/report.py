"""Results of an experiment, read from the ledger's records alone (never from memory of the run, nor
from `outputs/`): `results.json` (one entry per evaluated run), `results.md` (mean ± std over seeds)
and plots.
"""

from __future__ import annotations

import json
import shutil
from collections import defaultdict
from pathlib import Path

import numpy as np
from scipy.stats import binomtest

from lerobot_hop.experiment.budget import first_near_best, needs_more_steps, smoothed
from lerobot_hop.experiment.config import (
    ARMS,
    BASELINE_ARMS,
    CONDITIONS,
    DEPTH_ARMS,
    ExperimentConfig,
    observation_of,
)
from lerobot_hop.experiment.ledger import Ledger
from lerobot_hop.experiment.plan import Run
from lerobot_hop.experiment.select import best
from lerobot_hop.experiment.units import Unit

_SELECTION_RULE = (best.__doc__ or "").rstrip(".").lower()


def wilson(successes: int, episodes: int) -> tuple[float, float]:
    """The Wilson 95 % interval of a success rate."""
    interval = binomtest(successes, episodes).proportion_ci(0.95, method="wilson")
    return float(interval.low), float(interval.high)


def mcnemar(wins: int, losses: int) -> float:
    """Two-sided exact McNemar p-value from the discordant pairs (a won where b failed, and back)."""
    return float(binomtest(wins, wins + losses, 0.5).pvalue) if wins + losses else 1.0


def _test_entry(ledger: Ledger, run: Run, unit: Unit) -> dict | None:
    test = ledger.record(unit)
    if test is None:
        return None
    train = ledger.record(run.train) or {}
    return {
        "task": run.task,
        "arm": run.arm,
        "observation": run.observation,  # of the object: "pointcloud" or "depth" image
        "num_demos": run.num_demos,
        "seed": run.seed,
        "condition": test["condition"],
        "success_rate": test["success_rate"],
        "n_episodes": test["n_episodes"],
        "ci95": wilson(sum(test["successes"]), len(test["successes"])),
        "successes": test["successes"],
        "avg_max_reward": test["avg_max_reward"],
        "avg_sum_reward": test["avg_sum_reward"],
        "checkpoint_step": test["checkpoint_step"],
        "train_steps": train.get("steps"),
        "train_seconds": train.get("seconds"),
        "final_train_loss": train.get("final_loss"),
        "device": test["device"],
        "fingerprint": test["fingerprint"],
        **({"milestones": test["milestones"]} if "milestones" in test else {}),
    }


def collect(ledger: Ledger, runs: list[Run]) -> dict[str, list[dict]]:
    """The recorded evaluations of the plan's runs: "runs" (the tested checkpoint, per condition),
    "equal_budget" (the checkpoint at eval.equal_budget_step) and "validation" (every checkpoint,
    validation seeds)."""
    tested, equal, validation = [], [], []
    for run in runs:
        tested += [_test_entry(ledger, run, unit) for unit in run.evals.values()]
        if run.equal_budget is not None:
            equal.append(_test_entry(ledger, run, run.equal_budget))
        cell = {"task": run.task, "arm": run.arm, "num_demos": run.num_demos, "seed": run.seed}
        for step, unit in run.validations.items():
            if (record := ledger.record(unit)) is not None:
                scores = {k: record[k] for k in ("success_rate", "n_episodes", "avg_max_reward")}
                validation.append({**cell, "step": step, **scores})
    return {
        "runs": [e for e in tested if e],
        "equal_budget": [e for e in equal if e],
        "validation": validation,
    }


def benchmarked_step_costs(path: Path) -> dict[str, float]:
    """arm -> core-seconds per training step, from one `benchmarks/baselines.py` run's fp32 rows."""
    report = json.loads(path.read_text())
    return {row["arm"]: row["s_per_step"] * report["threads"] for row in report["rows"] if not row["bf16"]}


def equal_compute(ledger: Ledger, runs: list[Run], step_costs: dict[str, float] | None = None) -> list[dict]:
    """Every run's validated checkpoint nearest the same training cost: per task and number of demos,
    the cheapest arm's whole budget in core-seconds. An arm's cost per step is its `step_costs` entry
    (one benchmark, one machine), else the median over its runs there of their logged training
    seconds x threads (which mixes machines, and counts a run slowed by a neighbour as dearer). Each
    checkpoint is scored on its validation episodes, which did not choose it (its step is fixed by
    the cost alone)."""
    step_costs = step_costs or {}
    cells: dict[tuple, list[tuple[Run, float, dict[int, dict]]]] = defaultdict(list)
    for run in runs:
        per_step = step_costs.get(run.arm) or ledger.core_seconds_per_step(run.train)
        scored = {step: r for step, unit in run.validations.items() if (r := ledger.record(unit))}
        if per_step and scored:
            cells[(run.task, run.num_demos)].append((run, per_step, scored))
    entries = []
    for cell in cells.values():
        costs: dict[str, list[float]] = defaultdict(list)
        for run, per_step, _ in cell:
            costs[run.arm].append(per_step)
        per_step_of = {arm: float(np.median(c)) for arm, c in costs.items()}
        cost = min(max(run.validations) * per_step_of[run.arm] for run, _, _ in cell)
        for run, _, scored in cell:
            per_step = per_step_of[run.arm]
            step = min(scored, key=lambda s: abs(s * per_step - cost))
            record = scored[step]
            entries.append(
                {
                    "task": run.task,
                    "arm": run.arm,
                    "num_demos": run.num_demos,
                    "seed": run.seed,
                    "condition": "nominal",
                    "core_hours": cost / 3600,
                    "priced_by": "benchmark" if run.arm in step_costs else "training logs",
                    "checkpoint_step": step,
                    "checkpoint_core_hours": step * per_step / 3600,
                    "success_rate": record["success_rate"],
                    "successes": record["successes"],
                }
            )
    return entries


def summarise(entries: list[dict]) -> dict[tuple, dict]:
    """(task, arm, num_demos, condition) -> mean, std and count over seeds, and the Wilson interval of
    the episodes pooled over seeds."""
    groups: dict[tuple, list[dict]] = defaultdict(list)
    for e in entries:
        groups[(e["task"], e["arm"], e["num_demos"], e["condition"])].append(e)
    summary = {}
    for key, group in sorted(groups.items(), key=lambda kv: _row_order(*kv[0])):
        rates = [e["success_rate"] for e in group]
        successes = sum(sum(e["successes"]) for e in group)
        episodes = sum(len(e["successes"]) for e in group)
        summary[key] = {
            "mean": float(np.mean(rates)),
            "std": float(np.std(rates)),
            "seeds": len(rates),
            "episodes": episodes,
            "ci95": wilson(successes, episodes),
            "checkpoint_steps": [e["checkpoint_step"] for e in group],
        }
    return summary


# each arm is paired with the HOP-pretrained arm that observes what it observes
REFERENCE_OF = {"pointcloud": "hop_pretrained", "depth": "hop_depth_pretrained"}


def paired_tests(entries: list[dict]) -> list[dict]:
    """Each observation's HOP-pretrained arm (`REFERENCE_OF`) against every other arm observing the
    same, on the same (seed, episode) pairs: McNemar's exact test."""
    by_arm: dict[tuple, dict[str, dict[int, list[bool]]]] = defaultdict(lambda: defaultdict(dict))
    for e in entries:
        by_arm[(e["task"], e["num_demos"], e["condition"])][e["arm"]][e["seed"]] = e["successes"]
    tests = []
    for (task, demos, condition), arms in sorted(
        by_arm.items(), key=lambda kv: (kv[0][0], kv[0][1], CONDITIONS.index(kv[0][2]))
    ):
        for arm in sorted(arms, key=_arm_order):
            reference = REFERENCE_OF[observation_of(arm)]
            seeds = sorted(set(arms.get(reference, {})) & set(arms[arm]))
            pairs = [p for s in seeds for p in zip(arms[reference][s], arms[arm][s], strict=False)]
            if arm == reference or not pairs:
                continue
            wins = sum(a and not b for a, b in pairs)
            losses = sum(b and not a for a, b in pairs)
            tests.append(
                {
                    "task": task,
                    "num_demos": demos,
                    "condition": condition,
                    "reference": reference,
                    "arm": arm,
                    "pairs": len(pairs),
                    "seeds": seeds,
                    "reference_only": wins,
                    "arm_only": losses,
                    "p_value": mcnemar(wins, losses),
                }
            )
    return tests


def milestones(entries: list[dict]) -> list[dict]:
    """Per cell (task, arm, demos, condition): the share of its test episodes, pooled over the seeds
    whose records have them, that reached each of the task's milestones, most reached first (stages
    on the way to success: lerobot-eval keeps their names sorted, not in the task's order), then
    success: where the failed episodes stopped."""
    groups: dict[tuple, list[dict]] = defaultdict(list)
    for e in entries:
        if e.get("milestones"):
            groups[(e["task"], e["arm"], e["num_demos"], e["condition"])].append(e)
    cells = []
    for (task, arm, demos, condition), group in sorted(groups.items(), key=lambda kv: _row_order(*kv[0])):
        names = list(group[0]["milestones"])
        episodes = sum(len(e["successes"]) for e in group)
        shares = {n: sum(sum(e["milestones"].get(n, [])) for e in group) / episodes for n in names}
        reached = dict(sorted(shares.items(), key=lambda kv: -kv[1]))
        success = sum(sum(e["successes"]) for e in group) / episodes
        cells.append(
            {
                "task": task,
                "arm": arm,
                "num_demos": demos,
                "condition": condition,
                "seeds": sorted(e["seed"] for e in group),
                "episodes": episodes,
                "reached": {**reached, "success": success},
            }
        )
    return cells


def budget_check(validation: list[dict], planned_seeds: dict[tuple, set[int]]) -> list[dict]:
    """Per cell (task, arm, demos): its validation success averaged over its seeds at each checkpoint
    they all reached, smoothed as the budget rule smooths, the rule's step on that curve and whether
    the budget was too short by it (`budget.needs_more_steps`). `complete` once every seed the config
    plans for the cell is in: the extension rule (docs/experiments.md#budgets-on-the-other-tasks)
    decides on complete cells only."""
    curves: dict[tuple, dict[int, dict[int, float]]] = defaultdict(lambda: defaultdict(dict))
    for v in validation:
        curves[(v["task"], v["arm"], v["num_demos"])][v["seed"]][v["step"]] = v["success_rate"]
    checks = []
    for (task, arm, demos), by_seed in sorted(curves.items(), key=lambda kv: _row_order(*kv[0], "nominal")):
        steps = sorted(set.intersection(*(set(curve) for curve in by_seed.values())))
        if len(steps) < 2:
            continue
        mean = [float(np.mean([curve[step] for curve in by_seed.values()])) for step in steps]
        smooth_mean = smoothed(mean)
        checks.append(
            {
                "task": task,
                "arm": arm,
                "num_demos": demos,
                "seeds": sorted(by_seed),
                "steps": steps,
                "mean_success": mean,
                "smoothed_success": smooth_mean,
                "rule_step": first_near_best(steps, smooth_mean),
                "needs_more_steps": needs_more_steps(steps, mean),
                "complete": planned_seeds.get((task, arm, demos), set()) <= set(by_seed),
            }
        )
    return checks


def planned_seeds(cfg: ExperimentConfig) -> dict[tuple, set[int]]:
    """(task, arm, demos) -> the seeds the config plans for that cell, over all its task entries."""
    planned: dict[tuple, set[int]] = defaultdict(set)
    for runs in cfg.tasks:
        for arm in runs.arms:
            for demos in runs.num_demos:
                planned[(runs.task, arm, demos)] |= set(runs.seeds)
    return planned


# The paper's real-robot table (BC finetuning of its depth prior, success over 20 rollouts): per task,
# its demos and each method's score. Its ImageNet columns need ImageNet-pretrained weights, which
# nothing here may download, so only HOP and Diffusion Policy have simulated counterparts.
PAPER_TABLE = {
    "hop_grasp_drop": (15, {"HOP": 0.80, "Diffusion Policy": 0.90, "ImageNet-ZS": 0.90, "ImageNet-F": 0.80}),
    "hop_grasp_pour": (15, {"HOP": 1.00, "Diffusion Policy": 0.20, "ImageNet-ZS": 0.80, "ImageNet-F": 0.70}),
    "hop_grasp_lift": (50, {"HOP": 0.65, "Diffusion Policy": 0.30, "ImageNet-ZS": 0.30, "ImageNet-F": 0.35}),
}
# the simulated columns, the paper's own setting (depth) first; and per observation its diffusion arm,
# whose paired difference from that observation's HOP arm (`REFERENCE_OF`) is set against the paper's
PAPER_TABLE_ARMS = (
    "hop_depth_pretrained",
    "diffusion_depth",
    "hop_pretrained",
    "diffusion",
    "hop_scratch",
    "act",
)
PAPER_DIFFUSION_ARMS = ("diffusion_depth", "diffusion")


def _direction(test: dict | None, paper: float) -> str:
    """HOP minus diffusion in points on the episodes both ran (so a seed one arm lacks counts for
    neither), with its paired p, and whether it points the paper's way."""
    if test is None:
        return "–"
    difference = round(100 * (test["reference_only"] - test["arm_only"]) / test["pairs"])
    side = "as" if difference and (difference > 0) == (paper > 0) else "against"
    if test["p_value"] < 0.05:
        verdict = f"{side} the paper"
    else:
        verdict = f"level (its sign {side} the paper's)" if difference else "level"
    return f"{difference:+d} pts (p = {test['p_value']:.2g}): {verdict}"


def paper_table(results: dict) -> list[str]:
    """The paper's real-robot table beside its simulated cells (nominal test, each cell's interval and
    seeds x episodes) and, per observation, whether HOP vs diffusion points the paper's way."""
    summary = summarise(results["runs"])
    tests = {(t["task"], t["num_demos"], t["condition"], t["arm"]): t for t in results["paired"]}
    lines = _header(
        "task (demos)", "paper: HOP", "paper: Diffusion Policy",
        *(f"{observation_of(arm)}: {arm}" for arm in PAPER_TABLE_ARMS),
        "HOP − diffusion: paper", *(observation_of(arm) for arm in PAPER_DIFFUSION_ARMS),
    )  # fmt: skip
    for task, (demos, paper) in PAPER_TABLE.items():
        cells = [
            _cell(s) if (s := summary.get((task, arm, demos, "nominal"))) else "–" for arm in PAPER_TABLE_ARMS
        ]
        difference = paper["HOP"] - paper["Diffusion Policy"]
        directions = [
            _direction(tests.get((task, demos, "nominal", diffusion)), difference)
            for diffusion in PAPER_DIFFUSION_ARMS
        ]
        lines.append(
            f"| {task} ({demos}) | {paper['HOP']:.2f} | {paper['Diffusion Policy']:.2f} | "
            + " | ".join([*cells, f"{round(100 * difference):+d} pts", *directions])
            + " |"
        )
    return lines


def _paper_table_section(results: dict) -> list[str]:
    return [
        "",
        "The paper's real-robot table (depth, 20 rollouts) beside the simulated nominal tests; HOP minus "
        "diffusion in points per observation, with the paired test's p, against the paper's difference.",
        "",
        *paper_table(results),
        "",
        "The paper's ImageNet-ZS and ImageNet-F columns ("
        + "; ".join(
            f"{task} {paper['ImageNet-ZS']:.2f} / {paper['ImageNet-F']:.2f}"
            for task, (_, paper) in PAPER_TABLE.items()
        )
        + ") are not simulated: they need ImageNet-pretrained weights, which cannot be downloaded here.",
    ]


# a page that shows the paper's table holds it between these lines; publishing rewrites what is between
PAPER_TABLE_BLOCK = (
    "<!-- paper table: written from the ledger by lerobot_hop.experiment -->",
    "<!-- /paper table -->",
)


def paper_table_block(page: Path) -> tuple[str, list[str], str]:
    """`page` split around its paper-table block: the text before, the block's lines, the text after."""
    begin, end = PAPER_TABLE_BLOCK
    text = page.read_text()
    if text.count(begin) != 1 or text.count(end) != 1 or text.index(begin) > text.index(end):
        raise ValueError(f"{page}: the paper's table goes between one line {begin!r} and, below it, {end!r}")
    head, rest = text.split(begin)
    block, tail = rest.split(end)
    return head + begin, block.strip("\n").splitlines(), end + tail


def write_paper_table(page: Path, table: list[str]) -> None:
    head, _, tail = paper_table_block(page)
    page.write_text("\n".join([head, *table, tail]))


def _row_order(task: str, arm: str, num_demos: int, condition: str) -> tuple:
    return task, _arm_order(arm), num_demos, CONDITIONS.index(condition)


def _arm_order(arm: str) -> int:
    return ARMS.index(arm) if arm in ARMS else len(ARMS)


def _cell(s: dict) -> str:
    low, high = s["ci95"]
    per_seed = s["episodes"] // s["seeds"]
    spread = f" ± {s['std']:.0%}" if s["seeds"] > 1 else ""  # one seed has no spread to show
    return f"{s['mean']:.0%}{spread} [{low:.0%}–{high:.0%}] ({s['seeds']}×{per_seed})"


def _protocol(cfg: ExperimentConfig) -> list[str]:
    e, arms = cfg.eval, {arm for runs in cfg.tasks for arm in runs.arms}
    lines = []
    for label, names, training in (
        ("hop arms", [a for a in ARMS if a not in BASELINE_ARMS], cfg.bc),
        ("diffusion", [a for a in BASELINE_ARMS if a != "act"], cfg.baseline),
        ("ACT", ["act"], cfg.training("act")),
    ):
        used = [a for a in names if a in arms]
        if used:
            budget = f"{training.steps} steps at batch {training.batch_size}"
            steps = training.checkpoint_steps()
            lines.append(f"- {label} ({', '.join(used)}): {budget}, checkpoints at {steps}")
    if any(a in arms for a in BASELINE_ARMS):
        d, act = cfg.diffusion, cfg.act
        lines.append(
            f"- diffusion: LeRobot's, down_dims {d.down_dims}, predicting the {d.prediction_type} "
            f"(lr {d.lr:g}, {d.warmup_steps} warmup steps; on the depth image lr {d.image_lr:g}, "
            f"{d.image_warmup_steps} warmup steps), {d.noise_scheduler_type} "
            f"{d.num_inference_steps} steps, horizon {d.horizon}, {d.n_action_steps} actions per query; "
            "ACT: LeRobot's, dim_model "
            f"{act.dim_model}, feed-forward {act.dim_feedforward}, chunk {act.chunk_size}, "
            f"{act.n_action_steps} actions per query; on the point cloud both see it flattened as "
            "environment_state, normalised"
        )
    if e.validation_episodes:
        lines.append(
            f"- every checkpoint scored on {e.validation_episodes} validation episodes (seeds from "
            f"{e.validation_seed}); the tested one: {_SELECTION_RULE}"
        )
    else:
        lines.append("- no validation: the final checkpoint is tested")
    lines.append(f"- test: {e.n_episodes} episodes per run (seeds from {e.seed}, the same for every arm)")
    return lines


def _header(*columns: str) -> list[str]:
    """A markdown table's header and separator rows."""
    return ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]


def _per_run(results: dict) -> list[str]:
    """One row per run (task, arm, demos, seed): its validation curve, the checkpoint it chose, and that
    checkpoint's test successes per condition, so a cell's spread over seeds can be read off."""
    curves: dict[tuple, list[str]] = defaultdict(list)
    for v in sorted(results["validation"], key=lambda v: v["step"]):
        curves[(v["task"], v["arm"], v["num_demos"], v["seed"])].append(f"{v['success_rate']:.0%}")
    tests: dict[tuple, dict[str, dict]] = defaultdict(dict)
    for r in results["runs"]:
        tests[(r["task"], r["arm"], r["num_demos"], r["seed"])][r["condition"]] = r
    if not tests:
        return []
    lines = [
        "",
        "Per run: each checkpoint's validation success (in step order), the tested checkpoint's step, and "
        "its test successes.",
        "",
        *_header("task", "arm", "demos", "seed", "validation", "tested step", *CONDITIONS),
    ]
    for key in sorted(tests, key=lambda k: (*_row_order(k[0], k[1], k[2], "nominal"), k[3])):
        task, arm, demos, seed = key
        step = next(iter(tests[key].values()))["checkpoint_step"]
        cells = [
            f"{r['success_rate']:.0%} ({sum(r['successes'])}/{r['n_episodes']})"
            if (r := tests[key].get(c))
            else "–"
            for c in CONDITIONS
        ]
        curve = "/".join(curves.get(key, [])) or "–"
        lines.append(f"| {task} | {arm} | {demos} | {seed} | {curve} | {step} | " + " | ".join(cells) + " |")
    return lines


def _milestones_table(cells: list[dict]) -> list[str]:
    """Where each cell's test episodes stopped: the share reaching each milestone, in order."""
    if not cells:
        return []
    lines = [
        "",
        "Where the test episodes stop: the share of a cell's test episodes that reached each of the task's "
        'milestones (recorded by lerobot-eval from the env\'s `info["metrics"]`, LeRobot >= 0.7), then '
        "success; pooled over the seeds whose records have them.",
        "",
        *_header("task", "arm", "demos", "condition", "seeds × episodes", "milestones reached"),
    ]
    for c in cells:
        stages = " → ".join(f"{name} {share:.0%}" for name, share in c["reached"].items())
        per_seed = c["episodes"] // len(c["seeds"])
        lines.append(
            f"| {c['task']} | {c['arm']} | {c['num_demos']} | {c['condition']} | "
            f"{len(c['seeds'])}×{per_seed} | {stages} |"
        )
    return lines


def _budget_check_table(checks: list[dict]) -> list[str]:
    """The budget check per cell, and per task whether its complete cells ask for longer runs."""
    if not checks:
        return []
    lines = [
        "",
        "Budget check: each cell's validation success averaged over its seeds per checkpoint, smoothed over "
        "each checkpoint and its neighbours; the rule's step is the first within 10 points of the best, as "
        "the budget rule reads a calibration curve. A cell whose rule's step is its last checkpoint was "
        "still climbing; a task with such a complete cell (every planned seed in) trains every arm longer "
        "(docs/experiments.md#budgets-on-the-other-tasks).",
        "",
    ]
    lines += _header(
        "task", "demos", "arm", "seeds", "smoothed validation", "rule's step", "still climbing", "complete"
    )  # fmt: skip
    for c in checks:
        curve = "/".join(f"{x:.0%}" for x in c["smoothed_success"])
        seeds = ", ".join(map(str, c["seeds"]))
        lines.append(
            f"| {c['task']} | {c['num_demos']} | {c['arm']} | {seeds} | {curve} | {c['rule_step']} | "
            f"{'yes' if c['needs_more_steps'] else 'no'} | {'yes' if c['complete'] else 'no'} |"
        )
    for task in sorted({c["task"] for c in checks}):
        cells = [c for c in checks if c["task"] == task]
        climbing = sorted({c["arm"] for c in cells if c["complete"] and c["needs_more_steps"]})
        if climbing:
            verdict = f"still climbing ({', '.join(climbing)}): every arm on it trains longer"
        else:
            waiting = any(not c["complete"] for c in cells)
            verdict = "no complete cell still climbing" + ("; cells still to complete" if waiting else "")
        lines.append(f"- {task}: {verdict}")
    return lines


def markdown(cfg: ExperimentConfig, results: dict) -> str:
    lines = [
        f"# HOP BC experiment — scale `{cfg.scale}`",
        "",
        *_protocol(cfg),
        "",
        "Each cell: success of the tested checkpoint, mean ± std over seeds (where more than one), [Wilson "
        "95 % interval of the episodes pooled over seeds] (seeds × episodes).",
        "",
        *_header("task", "arm", "observation", "demos", *CONDITIONS),
    ]
    rows: dict[tuple, dict[str, str]] = defaultdict(dict)
    for (task, arm, demos, condition), s in summarise(results["runs"]).items():
        rows[(task, arm, demos)][condition] = _cell(s)
    for (task, arm, demos), cells in rows.items():
        conditions = " | ".join(cells.get(c, "–") for c in CONDITIONS)
        lines.append(f"| {task} | {arm} | {observation_of(arm)} | {demos} | {conditions} |")
    if set(PAPER_TABLE) <= {runs.task for runs in cfg.tasks}:
        lines += _paper_table_section(results)
    lines += _per_run(results)
    if results["equal_budget"]:
        step = cfg.eval.equal_budget_step
        lines += ["", f"Equal budget: every arm's checkpoint at step {step}, nominal.", ""]
        lines += _header("task", "arm", "demos", "success")
        for (task, arm, demos, _), s in summarise(results["equal_budget"]).items():
            lines.append(f"| {task} | {arm} | {demos} | {_cell(s)} |")
    if results.get("equal_compute"):
        lines += [
            "",
            "Equal compute: every arm's checkpoint nearest the same training core-hours (the cheapest "
            "arm's budget, per task and demos), scored on its validation episodes, which did not choose it. "
            "An arm's step is priced by the benchmark of every arm on one machine"
            + (f" (`{cfg.step_costs}`)" if cfg.step_costs else "")
            + ", else by its runs' training logs (machines differ: read those within one machine).",
            "",
            *_header(
                "task", "demos", "core-hours", "arm", "priced by", "checkpoint steps", "validation success"
            ),
        ]
        cost = {(e["task"], e["num_demos"]): e["core_hours"] for e in results["equal_compute"]}
        priced = {(e["task"], e["arm"], e["num_demos"]): e["priced_by"] for e in results["equal_compute"]}
        for (task, arm, demos, _), s in summarise(results["equal_compute"]).items():
            steps = ", ".join(map(str, sorted(s["checkpoint_steps"])))
            lines.append(
                f"| {task} | {demos} | {cost[(task, demos)]:.2f} | {arm} | {priced[(task, arm, demos)]} "
                f"| {steps} | {_cell(s)} |"
            )
    lines += _milestones_table(results.get("milestones", []))
    lines += _budget_check_table(results.get("budget_check", []))
    if results["paired"]:
        lines += [
            "",
            "Paired tests (same seeds, same test episodes): each arm against the HOP-pretrained arm that "
            "observes the same, McNemar's exact test, two-sided.",
            "",
        ]
        lines += _header(
            "task", "demos", "condition", "reference", "arm", "pairs", "only the reference won",
            "only the arm won", "p",
        )  # fmt: skip
        for t in results["paired"]:
            lines.append(
                f"| {t['task']} | {t['num_demos']} | {t['condition']} | {t['reference']} | {t['arm']} | "
                f"{t['pairs']} | {t['reference_only']} | {t['arm_only']} | {t['p_value']:.2g} |"
            )
    return "\n".join(lines) + "\n"


def _nominal_points(summary: dict[tuple, dict], task: str, arm: str) -> list[tuple[int, dict]]:
    return sorted((k[2], v) for k, v in summary.items() if k[:2] == (task, arm) and k[3] == "nominal")


def _interval_bars(stats: list[dict]) -> np.ndarray:
    """Error bars from each mean to the ends of its Wilson interval (episodes pooled over seeds)."""
    bars = [[s["mean"] - s["ci95"][0] for s in stats], [s["ci95"][1] - s["mean"] for s in stats]]
    return np.clip(np.array(bars), 0.0, None)  # a mean over unequal seeds may sit outside the pooled interval


def _plot_success_vs_demos(ax, summary: dict[tuple, dict], task: str) -> None:
    demo_counts = sorted({k[2] for k in summary if k[0] == task})
    extent = max(demo_counts) - min(demo_counts) or max(demo_counts)
    spread = 0.02 * extent  # arms side by side
    drawn = [arm for arm in ARMS if _nominal_points(summary, task, arm)]
    for i, arm in enumerate(drawn):
        points = _nominal_points(summary, task, arm)
        if points:
            means = [p[1]["mean"] for p in points]
            style = "--" if arm in DEPTH_ARMS else "-"
            x = [p[0] + (i - (len(drawn) - 1) / 2) * spread for p in points]
            seeds = "/".join(str(p[1]["seeds"]) for p in points)
            label = f"{arm} (seeds per point: {seeds})"
            yerr = _interval_bars([p[1] for p in points])
            ax.errorbar(x, means, yerr=yerr, fmt=style, marker="o", capsize=4, label=label)
    ax.set_xticks(demo_counts)
    ax.set_xlim(min(demo_counts) - 0.15 * extent, max(demo_counts) + 0.15 * extent)
    ax.set(title=task, xlabel="demos", ylabel="success rate (nominal; bars: Wilson 95 %)", ylim=(-0.05, 1.05))
    ax.legend(fontsize=7)


def _plot_conditions(ax, summary: dict[tuple, dict], task: str) -> None:
    demos = max(k[2] for k in summary if k[0] == task)
    arms = [a for a in ARMS if any(k[:3] == (task, a, demos) for k in summary)]
    conditions = [c for c in CONDITIONS if any(k == (task, a, demos, c) for a in arms for k in summary)]
    width = 0.8 / len(conditions)
    for i, condition in enumerate(conditions):
        stats = [summary.get((task, a, demos, condition)) for a in arms]
        means = [s["mean"] if s else 0.0 for s in stats]
        x = np.arange(len(arms)) + i * width
        yerr = _interval_bars([s or {"mean": 0.0, "ci95": (0.0, 0.0)} for s in stats])
        ax.bar(x, means, width, yerr=yerr, capsize=3, label=condition)
        for xi, stat in zip(x, stats, strict=True):
            if stat:  # seeds x episodes behind the bar
                per_seed = stat["episodes"] // stat["seeds"]
                ax.text(xi, stat["ci95"][1] + 0.02, f"{stat['seeds']}×{per_seed}", ha="center", fontsize=6)
    ax.set_xticks(np.arange(len(arms)) + width * (len(conditions) - 1) / 2, arms, rotation=20, fontsize=8)
    ax.set(title=f"{task}, {demos} demos", ylabel="success rate (bars: Wilson 95 %)", ylim=(0, 1.2))
    ax.legend(fontsize=8, loc="upper center", ncol=len(conditions))


def _plot_success_vs_steps(ax, validation: list[dict], task: str, demos: int) -> None:
    """Validation success of every checkpoint, mean over seeds (band: min to max)."""
    for arm in ARMS:
        by_step: dict[int, list[float]] = defaultdict(list)
        for v in validation:
            if (v["task"], v["num_demos"], v["arm"]) == (task, demos, arm):
                by_step[v["step"]].append(v["success_rate"])
        if not by_step:
            continue
        steps = sorted(by_step)
        rates = [by_step[s] for s in steps]
        seeds = max(len(r) for r in rates)
        line = ax.plot(
            steps,
            [np.mean(r) for r in rates],
            "--" if arm in DEPTH_ARMS else "-",
            marker="o",
            markersize=3,
            label=f"{arm} ({seeds} seed{'s' if seeds > 1 else ''})",
        )
        ax.fill_between(
            steps, [min(r) for r in rates], [max(r) for r in rates], color=line[0].get_color(), alpha=0.15
        )
    ax.set(
        title=f"{task}, {demos} demos",
        xlabel="training step",
        ylabel="validation success",
        ylim=(-0.05, 1.05),
    )
    ax.legend(fontsize=7)


def _figure(cells: list, draw, out: Path, width: float = 5) -> Path:
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(cells), figsize=(width * len(cells), 4), squeeze=False)
    for ax, cell in zip(axes[0], cells, strict=True):
        draw(ax, *cell)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def plot(ledger: Ledger, results: dict, runs: list[Run], out: Path) -> list[Path]:
    """success_vs_steps.png (validation curves), success_vs_demos.png and conditions.png (per task)
    and loss_curves.png, from what exists so far."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    summary = summarise(results["runs"])
    tasks = sorted({e["task"] for e in results["runs"]})
    written = []
    curves_of = sorted({(v["task"], v["num_demos"]) for v in results["validation"]})
    if curves_of:
        cells = [(results["validation"], task, demos) for task, demos in curves_of]
        written.append(_figure(cells, _plot_success_vs_steps, out / "success_vs_steps.png", width=6))
    for name, draw in (("success_vs_demos", _plot_success_vs_demos), ("conditions", _plot_conditions)):
        if tasks:
            written.append(_figure([(summary, task) for task in tasks], draw, out / f"{name}.png"))

    curves = [(run, (ledger.record(run.train) or {}).get("loss_curve")) for run in runs]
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
            ax.plot(
                steps,
                losses,
                styles.get(run.task, "-"),
                color=f"C{_arm_order(run.arm)}",
                alpha=0.7,
                label=label,
            )
        ax.set(xlabel="BC training step", ylabel="training loss (each policy's own)", yscale="log")
        ax.legend(fontsize=8)
        fig.tight_layout()
        written.append(out / "loss_curves.png")
        fig.savefig(written[-1], dpi=120)
        plt.close(fig)
    return written


def results_of(cfg: ExperimentConfig, ledger: Ledger, runs: list[Run]) -> dict:
    """Everything the report shows, from the ledger's records alone."""
    results: dict = {"scale": cfg.scale, **collect(ledger, runs)}
    results["paired"] = paired_tests(results["runs"])
    step_costs = benchmarked_step_costs(cfg.step_costs) if cfg.step_costs else None
    results["equal_compute"] = equal_compute(ledger, runs, step_costs)
    results["milestones"] = milestones(results["runs"])
    results["budget_check"] = budget_check(results["validation"], planned_seeds(cfg))
    results["summary"] = [
        {"task": task, "arm": arm, "observation": observation_of(arm), "num_demos": n, "condition": c, **v}
        for (task, arm, n, c), v in summarise(results["runs"]).items()
    ]
    return results


def write_report(cfg: ExperimentConfig, ledger: Ledger, runs: list[Run]) -> dict:
    """results.json, results.md and the plots; published, they are copied to `publish_dir` and the
    paper's table is rewritten in its pages."""
    out = cfg.output_dir
    out.mkdir(parents=True, exist_ok=True)
    results = results_of(cfg, ledger, runs)
    (out / "results.json").write_text(json.dumps(results, indent=2))
    (out / "results.md").write_text(markdown(cfg, results))
    written = [out / "results.json", out / "results.md", *plot(ledger, results, runs, out)]
    if cfg.publish_dir is not None:
        cfg.publish_dir.mkdir(parents=True, exist_ok=True)
        for path in written:
            shutil.copy2(path, cfg.publish_dir / path.name)
        table = paper_table(results) if cfg.paper_table_pages else []
        for page in cfg.paper_table_pages:
            write_paper_table(page, table)
    return results
