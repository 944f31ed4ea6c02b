"""HOP-init vs scratch vs scratch + EMA PPO (the paper's sample-efficiency comparison; optionally
DAPG on demonstrations), then the robustness of the finetuned policies: train every arm x seed,
evaluate, aggregate.

    hop-rl-compare --config_path=lerobot_hop/rl/configs/cpu.yaml --policy_path=PRIOR/pretrained_model \\
        [--seeds='[0,1,2]'] [--jobs=2] [--output_dir=outputs/rl_compare] \\
        [--results=results/cpu/rl.json] [--success_thresholds='[0.2]'] [--return_thresholds='[R,...]'] \\
        [--robustness_episodes=8] [--arms='[hop,scratch,scratch_ema,dapg]' --dapg_root=CORPUS/dataset] \\
        [--dry_run=true] [-- extra flags for every run, e.g. --total_env_steps=30000]

(= `python -m lerobot_hop.rl.compare`). `--config_path` is the runs' `hop-rl` config (a scale file),
and the flags after `--` are `hop-rl` flags for every run. Every run is a cached unit
(`lerobot_hop.experiment.units`): `python -m lerobot_hop.rl` (`hop-rl`) in its own process under
OUTPUT_DIR/<arm>/seed<k>, then one `python -m lerobot_hop.rl.evaluate` (`hop-rl-evaluate`) of its last
checkpoint per condition: nominal, a weight-equal force on the held
object, the held-out objects (the same episode seeds for every arm), in
OUTPUT_DIR/<arm>/seed<k>/robustness/<condition>. Finished units are skipped and an interrupted run
resumes from its last checkpoint, so rerunning the command continues; `--jobs` runs that many units
side by side. RESULTS gets, per arm and seed, the eval curves (env steps, success, return), the env
steps to reach each threshold (null: not reached), and the robustness numbers; beside it a plot of
the curves and a markdown table.
"""

from __future__ import annotations

import csv
import json
import shlex
import sys
from dataclasses import dataclass, field
from pathlib import Path

import draccus
import numpy as np

from lerobot_hop.choices import Choice, listed
from lerobot_hop.envs.configs import CONDITION_FLAGS, CONDITIONS
from lerobot_hop.experiment.units import Unit, run_units
from lerobot_hop.rl.config import RLConfig
from lerobot_hop.rl.evaluate import RESULT, split_overrides

RL_CONFIG = Path("lerobot_hop/rl/configs/cpu.yaml")  # the runs' hop-rl config unless --config_path


class Arm(Choice):
    hop = "hop"  # the prior, finetuned
    scratch = "scratch"  # the same network from scratch
    scratch_ema = "scratch_ema"  # from scratch, in the EMA action space
    dapg = "dapg"  # from scratch, with DAPG's BC term on demonstrations (--dapg_root)


ARMS = {  # arm -> flags of `python -m lerobot_hop.rl` ("dapg" adds the demonstrations' flags)
    Arm.hop: ["--init=prior"],
    Arm.scratch: ["--init=scratch"],
    Arm.scratch_ema: ["--init=scratch", "--action_space=ema"],
    Arm.dapg: ["--init=scratch"],
}
DEFAULT_ARMS = [Arm.hop, Arm.scratch, Arm.scratch_ema]


@dataclass
class CompareConfig:
    """`--config_path` is the runs' hop-rl config (default lerobot_hop/rl/configs/cpu.yaml); the flags
    after `--` are hop-rl flags for every run, e.g. `-- --total_env_steps=30000`."""

    policy_path: str  # the prior (a hop pretrained_model folder); scratch arms take its config and scaling
    # the arms to train, each from every seed
    arms: list[Arm] = field(default_factory=lambda: list(DEFAULT_ARMS), metadata=listed(Arm, many=True))
    dapg_root: str | None = None  # demonstrations for the dapg arm (e.g. the retargeted corpus)
    dapg_repo_id: str = "local/hop"  # their repo id
    seeds: list[int] = field(default_factory=lambda: [0, 1, 2])  # one run per arm and seed
    output_dir: Path = Path("outputs/rl_compare")  # the runs: OUTPUT_DIR/<arm>/seed<k>
    results: Path = Path("results/cpu/rl.json")  # the results; the table (.md) and the plot (.png) beside it
    success_thresholds: list[float] = field(default_factory=lambda: [0.2])  # eval success: steps to each
    return_thresholds: list[float] = field(default_factory=list)  # eval return: steps to each
    robustness_episodes: int = 8  # episodes per robustness condition of each final checkpoint
    jobs: int = 1  # units side by side (each gets cores / jobs threads)
    dry_run: bool = False  # print the commands of the units to run, and stop
    # not flags: what `parse` splits off the command line (--config_path, the flags after --)
    rl_config: Path = field(default=RL_CONFIG, init=False)
    train_overrides: list[str] = field(default_factory=list, init=False)

    def __post_init__(self) -> None:
        for name in ("arms", "seeds"):
            if not getattr(self, name):
                raise ValueError(f"{name} is empty: give at least one")
        if Arm.dapg in self.arms and not self.dapg_root:
            raise ValueError(f"arms={self.arms} has dapg, which needs --dapg_root (its demonstrations)")
        for name in ("jobs", "robustness_episodes"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")


def parse(argv: list[str]) -> CompareConfig:
    """`[flags] [--config_path=FILE] [-- hop-rl flags]`: the flags are CompareConfig's; FILE and the
    hop-rl flags are the runs' (`rl_config`, `train_overrides`)."""
    own, overrides = split_overrides(argv)
    rest, config_path = [], None
    args = iter(own)
    for arg in args:
        if arg == "--config_path":
            config_path = next(args, None)
        elif arg.startswith("--config_path="):
            config_path = arg.split("=", 1)[1]
        else:
            rest.append(arg)
    if "--config_path" in own and config_path is None:
        raise SystemExit("--config_path needs a value: the runs' hop-rl config file")
    cfg = draccus.parse(CompareConfig, args=rest)
    cfg.rl_config = Path(config_path) if config_path else RL_CONFIG
    cfg.train_overrides = overrides
    return cfg


def train_command(cfg: CompareConfig, arm: Arm, seed: int) -> list[str]:
    run_dir = cfg.output_dir / arm / f"seed{seed}"
    command = [sys.executable, "-m", "lerobot_hop.rl", f"--config_path={cfg.rl_config}"]
    # every arm gets the prior's path: scratch arms take only its config and action scaling from it,
    # so the arms differ in their initial weights (and action space) alone
    command += [*ARMS[arm], f"--policy_path={cfg.policy_path}", f"--seed={seed}", f"--output_dir={run_dir}"]
    if arm == Arm.dapg:
        command += [f"--dapg.dataset_root={cfg.dapg_root}", f"--dapg.repo_id={cfg.dapg_repo_id}"]
    command += cfg.train_overrides
    if (run_dir / "checkpoints" / "last").exists():
        command.append("--resume=true")
    return command


def conditions(cfg: CompareConfig) -> dict[str, list[str]]:
    """The robustness conditions that exist for the task (the cabinet has no object to push)."""
    rl = draccus.parse(
        RLConfig, config_path=cfg.rl_config, args=[f"--policy_path={cfg.policy_path}", *cfg.train_overrides]
    )
    return {
        name: flags for name, flags in CONDITION_FLAGS.items() if not flags or hasattr(rl.env, "object_set")
    }


def evaluate_command(cfg: CompareConfig, run_dir: Path, workdir: Path, overrides: list[str]) -> list[str]:
    """`python -m lerobot_hop.rl.evaluate` of a run's last checkpoint under a condition's overrides."""
    command = [sys.executable, "-m", "lerobot_hop.rl.evaluate", f"--run_dir={run_dir}"]
    return [*command, f"--output_dir={workdir}", f"--episodes={cfg.robustness_episodes}", "--", *overrides]


def plan(cfg: CompareConfig) -> dict[tuple[Arm, int], tuple[Unit, dict[str, Unit]]]:
    """(arm, seed) -> its training unit and its evaluation unit per robustness condition."""
    evaluations = conditions(cfg)
    units = {}
    for arm in cfg.arms:
        for seed in cfg.seeds:
            run_dir = cfg.output_dir / arm / f"seed{seed}"
            train = Unit(f"ppo {arm} s{seed}", train_command(cfg, arm, seed), run_dir, resumes=True)
            evals = {}
            for name, overrides in evaluations.items():
                workdir = run_dir / "robustness" / name
                command = evaluate_command(cfg, run_dir, workdir, overrides)
                evals[name] = Unit(f"eval {arm} s{seed} {name}", command, workdir, needs=(train,))
            units[arm, seed] = (train, evals)
    return units


def eval_curve(run_dir: Path) -> dict[str, list[float]]:
    with (run_dir / "eval.csv").open() as f:
        rows = list(csv.DictReader(f))
    return {
        "env_steps": [int(r["env_steps"]) for r in rows],
        "success": [float(r["eval_success"]) for r in rows],
        "return": [float(r["eval_return"]) for r in rows],
    }


def steps_to_threshold(env_steps: list[int], values: list[float], threshold: float) -> int | None:
    """The first evaluated env step count at which `values` reach `threshold` (None: never)."""
    return next((steps for steps, value in zip(env_steps, values, strict=True) if value >= threshold), None)


def threshold_label(key: str, threshold: float) -> str:
    return f"{key} ≥ {threshold:g}"


def summarise(runs: dict[str, dict[str, dict]]) -> list[dict]:
    """Per arm: mean and std over seeds of the initial and final evaluation; per threshold the mean
    env steps to reach it over the seeds that did, how many did, and that mean's ratio to HOP's; per
    robustness condition the mean success and return."""
    rows = []
    for arm, seeds in runs.items():
        row: dict = {"arm": arm, "seeds": len(seeds)}
        for when, index in (("initial", 0), ("final", -1)):
            for key in ("success", "return"):
                values = [run["curve"][key][index] for run in seeds.values()]
                row[f"{when}_{key}"] = (float(np.mean(values)), float(np.std(values)))
        row["steps_to"] = {}
        for label in next(iter(seeds.values()))["steps_to"]:
            reached = [run["steps_to"][label] for run in seeds.values() if run["steps_to"][label] is not None]
            mean = float(np.mean(reached)) if reached else None
            row["steps_to"][label] = {"mean": mean, "reached": len(reached), "ratio_to_hop": None}
        row["robustness"] = {}
        for condition in CONDITIONS:
            results = [
                run["robustness"][condition] for run in seeds.values() if condition in run["robustness"]
            ]
            if results:
                row["robustness"][condition] = {
                    key: float(np.mean([result[f"eval_{key}"] for result in results]))
                    for key in ("success", "return")
                }
        rows.append(row)
    hop = next((row for row in rows if row["arm"] == "hop"), None)
    for row in rows:
        for label, entry in row["steps_to"].items():
            base = hop["steps_to"][label]["mean"] if hop else None
            entry["ratio_to_hop"] = entry["mean"] / base if entry["mean"] and base else None
    return rows


def markdown_tables(rows: list[dict]) -> str:
    """Three tables: learning (initial and final evaluation), env steps to each threshold (mean over
    the seeds that reached it, their count, the ratio to HOP's), robustness of the final policies."""

    def pm(value: tuple[float, float]) -> str:
        return f"{value[0]:.3g} ± {value[1]:.2g}"

    def table(header: list[str], body: list[list[str]]) -> list[str]:
        lines = ["| " + " | ".join(header) + " |", "|---" * len(header) + "|"]
        return lines + ["| " + " | ".join(cells) + " |" for cells in body] + [""]

    keys = ("initial_success", "final_success", "initial_return", "final_return")
    lines = table(
        ["arm", "seeds", *keys], [[r["arm"], str(r["seeds"]), *(pm(r[k]) for k in keys)] for r in rows]
    )
    labels = list(rows[0]["steps_to"])

    def steps(entry: dict, seeds: int) -> str:
        if entry["mean"] is None:
            return f"not reached (0/{seeds})"
        ratio = f", {entry['ratio_to_hop']:.2g}× HOP's" if entry["ratio_to_hop"] else ""
        return f"{entry['mean']:.0f} ({entry['reached']}/{seeds}{ratio})"

    lines += table(
        ["arm", *labels], [[r["arm"], *(steps(r["steps_to"][k], r["seeds"]) for k in labels)] for r in rows]
    )
    conditions = [c for c in CONDITIONS if c in rows[0]["robustness"]]
    body = [
        [
            r["arm"],
            *(
                f"{r['robustness'][c]['success']:.2f} / {r['robustness'][c]['return']:.0f}"
                for c in conditions
            ),
        ]
        for r in rows
    ]
    lines += table(["arm (success / return)", *conditions], body)
    return "\n".join(lines)


def plot(runs: dict[str, dict[str, dict]], path: Path) -> None:
    """Evaluation success and return vs env steps (mean ± std over seeds), and the final policies'
    return in each robustness condition."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 3.6))
    first_run = next(iter(next(iter(runs.values())).values()))
    conditions = [c for c in CONDITIONS if c in first_run["robustness"]]
    width = 0.8 / len(runs)
    for i, (arm, seeds) in enumerate(runs.items()):
        for ax, key in zip(axes[:2], ("success", "return"), strict=True):
            length = min(len(run["curve"][key]) for run in seeds.values())
            steps = next(iter(seeds.values()))["curve"]["env_steps"][:length]
            values = np.array([run["curve"][key][:length] for run in seeds.values()])
            mean, std = values.mean(0), values.std(0)
            ax.plot(steps, mean, label=arm)
            ax.fill_between(steps, mean - std, mean + std, alpha=0.2)
            ax.set(xlabel="env steps", ylabel=f"eval {key}")
        returns = np.array(
            [[run["robustness"][c]["eval_return"] for c in conditions] for run in seeds.values()]
        )
        x = np.arange(len(conditions)) + (i - (len(runs) - 1) / 2) * width
        axes[2].bar(x, returns.mean(0), width, yerr=returns.std(0), label=arm)
    axes[2].set(xticks=range(len(conditions)), xticklabels=conditions, ylabel="final policy's return")
    axes[0].legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    cfg = parse(sys.argv[1:] if argv is None else argv)
    units = plan(cfg)
    every_unit = [unit for train, evals in units.values() for unit in (train, *evals.values())]
    if cfg.dry_run:
        for unit in every_unit:
            if not unit.done.exists():
                print(shlex.join(unit.command))
        return
    outcomes = run_units(every_unit, cfg.jobs)
    failed = [outcome.unit.name for outcome in outcomes if not outcome.unit.done.exists()]
    if failed:
        raise SystemExit(f"not finished (see their logs): {', '.join(failed)}; rerun to continue")
    runs: dict[str, dict[str, dict]] = {str(arm): {} for arm in cfg.arms}
    for (arm, seed), (train, evals) in units.items():
        curve = eval_curve(train.workdir)
        run = {"curve": curve, "steps_to": {}}
        for key, thresholds in (("success", cfg.success_thresholds), ("return", cfg.return_thresholds)):
            for threshold in thresholds:
                steps = steps_to_threshold(curve["env_steps"], curve[key], threshold)
                run["steps_to"][threshold_label(key, threshold)] = steps
        run["robustness"] = {
            name: json.loads((unit.workdir / RESULT).read_text()) for name, unit in evals.items()
        }
        runs[str(arm)][f"seed{seed}"] = run
    summary = summarise(runs)
    cfg.results.parent.mkdir(parents=True, exist_ok=True)
    thresholds = {"success": cfg.success_thresholds, "return": cfg.return_thresholds}
    cfg.results.write_text(json.dumps({"thresholds": thresholds, "runs": runs, "summary": summary}, indent=2))
    cfg.results.with_suffix(".md").write_text(markdown_tables(summary))
    plot(runs, cfg.results.with_suffix(".png"))
    print(markdown_tables(summary))


if __name__ == "__main__":
    main()
