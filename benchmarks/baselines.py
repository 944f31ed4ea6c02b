"""Training speed of the BC arms as the `cpu` experiment runs them, fp32 beside LeRobot's bf16 switch.

The fp32 rows of one run are also the `cpu` grid's step costs (`step_costs` in its config): every
arm timed on one machine in one command, which prices its equal-compute table (the grid's own logged
training seconds come from whichever machine ran each run).

Each row runs the arm's first lerobot-train command of the experiment plan (`--scale=cpu`), cut to
`--steps`, on the scripted-expert demos recorded for it (a depth arm's with the depth image), in a
fresh process: s/step is the median of lerobot-train's logged step_s after its first window (wall
time: run it on an idle machine, or beside one experiment job with --threads 1 as the grid runs).
The switch is the running LeRobot's: `--accelerator.mixed_precision=bf16` on 0.7 (its lerobot-train
reads `--policy.use_amp` no more), `--policy.use_amp=true` on 0.6 (a bf16 autocast on a CPU); the
loss columns say whether its curve follows fp32's (same seed, same batches).

    .venv/bin/python benchmarks/baselines.py --json results/bench/baselines.json
    .venv/bin/python benchmarks/baselines.py --threads 1 --precisions fp32 --steps 100 \
        --arms hop_pretrained hop_scratch hand_only_pretrained diffusion act \
        --json results/bench/step_costs_cpu.json

Each `--variant=FLAGS` times the same commands again with extra lerobot-train flags, a row each
after the grid's command as it runs, so a cheaper size is priced against it:

    .venv/bin/python benchmarks/baselines.py --threads 1 --precisions fp32 --steps 40 \
        --arms diffusion_depth --variant=--policy.resize_shape=[32,32] --variant=--batch_size=32 \
        --json results/bench/diffusion_depth_sizes_cpu.json
"""

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
from importlib.util import find_spec
from pathlib import Path

from lerobot_hop.experiment.__main__ import parse
from lerobot_hop.experiment.ledger import environment
from lerobot_hop.experiment.plan import ENV, build_plan, ledger_of, needed_by

STEP = re.compile(r"\bstep:\S+ .*?\bloss:([0-9.eE+-]+).*?\bstep_s:([0-9.]+)")
ARMS = ("hop_scratch", "diffusion", "act")
# LeRobot's mixed-precision training switch: 0.7 moved it to the accelerate config
BF16 = (
    ["--accelerator.mixed_precision=bf16"]
    if find_spec("lerobot.configs.accelerator")
    else ["--policy.use_amp=true"]
)


def train(command: list[str], env: dict[str, str], log: Path) -> tuple[float, list[float]]:
    """(median s/step after the first log window, logged losses) of one lerobot-train run."""
    with log.open("w") as out:
        subprocess.run(command, stdout=out, stderr=subprocess.STDOUT, env=env, check=True)
    rows = [(float(loss), float(step_s)) for loss, step_s in STEP.findall(log.read_text())]
    return statistics.median(s for _, s in rows[1:] or rows), [loss for loss, _ in rows]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=60)
    parser.add_argument("--log-freq", type=int, default=10)
    parser.add_argument("--threads", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--arms", nargs="+", default=list(ARMS))
    parser.add_argument("--precisions", nargs="+", choices=["fp32", "bf16"], default=["fp32", "bf16"])
    parser.add_argument("--variant", action="append", default=[""], help="extra flags: a row each")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        cfg = parse(["--scale=cpu", f"--output_dir={tmp}"])
        for arm in args.arms:  # each arm's own training config (ACT has one of its own at `cpu`)
            training = cfg.training(arm)
            training.steps, training.log_freq, training.save_freq = args.steps, args.log_freq, None
        units, runs = build_plan(cfg)
        # each arm's first training command of the grid, a pretrained arm reading its released prior
        first = {run.arm: run.train.name for run in reversed(runs)}
        wanted = [first[arm] for arm in args.arms]
        to_run, _ = ledger_of(cfg, units, runs).plan(needed_by(units, wanted))
        unreleased = [u.name for u in to_run if u.name.startswith(("corpus", "pretrain"))]
        if unreleased:
            sys.exit(f"benchmark: these arms need a prior that is not released: {unreleased}")
        threads = str(args.threads)
        env = {**os.environ, **ENV, "OMP_NUM_THREADS": threads, "MKL_NUM_THREADS": threads}
        for demos in (u for u in to_run if u.name.startswith("demos")):
            subprocess.run(demos.command, env=env, check=True, capture_output=True)
        rows = []
        training = {u.name: u for u in to_run}
        runs_to_time = [
            (arm, name, amp, index, variant)
            for arm, name in zip(args.arms, wanted, strict=True)
            for index, variant in enumerate(args.variant)
            for amp in [precision == "bf16" for precision in args.precisions]
        ]
        for arm, name, amp, index, variant in runs_to_time:
            out = Path(tmp) / f"{arm}_{'amp' if amp else 'fp32'}_{index}"
            command = [
                a if not a.startswith("--output_dir=") else f"--output_dir={out}"
                for a in training[name].command
            ]
            command += ["--trackio.enable=false", *(BF16 if amp else []), *variant.split()]
            seconds, losses = train(command, env, Path(tmp) / f"{out.name}.log")
            row = {"arm": arm, "variant": variant, "bf16": amp, "s_per_step": seconds, "losses": losses}
            rows.append(row)
    for row in rows:
        same = [r for r in rows if r["arm"] == row["arm"]]
        fp32 = next((r for r in same if r["variant"] == row["variant"] and not r["bf16"]), row)
        grid = next(r for r in same if r["variant"] == args.variant[0] and r["bf16"] == row["bf16"])
        row["vs_grid_command"] = grid["s_per_step"] / row["s_per_step"]
        row["speedup_vs_fp32"] = fp32["s_per_step"] / row["s_per_step"]
        pairs = list(zip(row["losses"], fp32["losses"], strict=False))
        row["max_loss_rel_diff_vs_fp32"] = max(abs(a - b) / abs(b) for a, b in pairs) if pairs else None
    width = max(len(r["variant"] or "(grid)") for r in rows)
    print(f"{'arm':<22} {'variant':<{width}} {'bf16':<6} {'s/step':>7} {'speed-up':>9} {'vs grid':>8} "
          f"{'loss Δ vs fp32':>15}  losses")  # fmt: skip
    for r in rows:
        losses = " ".join(f"{x:.3g}" for x in r["losses"])
        print(f"{r['arm']:<22} {r['variant'] or '(grid)':<{width}} {r['bf16']!s:<6} {r['s_per_step']:7.3f} "
              f"{r['speedup_vs_fp32']:8.2f}x {r['vs_grid_command']:7.2f}x "
              f"{r['max_loss_rel_diff_vs_fp32']:14.1%}  {losses}")  # fmt: skip
    report = {
        "bf16_flags": BF16,
        "threads": args.threads,
        "environment": environment(str(args.threads)),
        "steps": args.steps,
        "batch_size": {arm: cfg.training(arm).batch_size for arm in args.arms},
        "rows": rows,
    }
    print(json.dumps(report))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=2))


if __name__ == "__main__":
    sys.exit(main())
