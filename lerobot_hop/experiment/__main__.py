"""`python -m lerobot_hop.experiment [--scale=demo|ci|cpu|paper] [--config_path=FILE] [overrides]`."""

from __future__ import annotations

import shlex
import sys
from pathlib import Path

import draccus

from lerobot_hop.experiment.config import CONFIGS_DIR, ExperimentConfig
from lerobot_hop.experiment.ledger import commit
from lerobot_hop.experiment.plan import build_plan, drop_unfilmed_videos, ledger_of, needed_by
from lerobot_hop.experiment.report import paper_table_block, write_report
from lerobot_hop.experiment.units import Outcome, console, run_units


def parse(argv: list[str]) -> ExperimentConfig:
    """`--scale=X` picks the packaged `configs/X.yaml` (unless `--config_path` is given)."""
    scale = "demo"
    rest = []
    for arg in argv:
        if arg.startswith("--scale="):
            scale = arg.split("=", 1)[1]
        else:
            rest.append(arg)
    config_path = None
    if not any(arg.startswith("--config_path") for arg in rest):
        config_path = CONFIGS_DIR / f"{scale}.yaml"
        if not config_path.exists():
            known = sorted(p.stem for p in CONFIGS_DIR.glob("*.yaml"))
            raise SystemExit(f"unknown scale {scale!r}: choose from {known} or give --config_path")
    return draccus.parse(ExperimentConfig, config_path=config_path, args=rest)


def main(argv: list[str] | None = None) -> int:
    cfg = parse(sys.argv[1:] if argv is None else argv)
    for page in cfg.paper_table_pages:  # a page that cannot take the table fails now, not hours in
        try:
            paper_table_block(page)
        except (OSError, ValueError) as error:
            raise SystemExit(f"paper_table_pages: {error}") from error
    units, runs = build_plan(cfg)
    ledger = ledger_of(cfg, units, runs)
    keep(cfg, ledger.sync(units), "results finished before they were recorded")
    to_run, covered = ledger.plan(needed_by(units, cfg.only) if cfg.only else units)
    if cfg.dry_run:
        recorded = {u.workdir for u in covered}
        for unit in [*to_run, *covered]:
            state = "ledger" if unit.workdir in recorded else "todo"
            if state == "todo" and unit.done.exists():  # done on these inputs? the runner asks the same
                state = "done" if unit.finished(ledger.fingerprint[unit.workdir]) else "stale: rerun"
            print(f"[{state}] {unit.name}\n    {shlex.join(unit.command)}")
        return 0

    def published(record: Path) -> list[Path]:
        """A new test result refreshes the published report, so the committed one never lags it."""
        if cfg.publish_dir is None or not record.name.startswith("test_"):
            return []
        write_report(cfg, ledger, runs)
        return [cfg.publish_dir, *cfg.paper_table_pages]

    def record(outcome: Outcome) -> None:
        if outcome.status != "ran":
            return
        drop_unfilmed_videos(outcome.unit)
        if (path := ledger.write(outcome.unit, outcome.seconds)) is not None:
            keep(cfg, [path, *ledger.released(outcome.unit), *published(path)], outcome.unit.name)

    outcomes = []
    if not cfg.report_only:
        outcomes = run_units(to_run, cfg.jobs, on_finish=record, fingerprints=ledger.fingerprint)
    results = write_report(cfg, ledger, runs)
    failed = [o for o in outcomes if o.status in ("failed", "blocked")]
    console.rule("[bold]results")
    console.print((cfg.output_dir / "results.md").read_text())
    console.print(f"{len(results['runs'])} evaluations in {cfg.output_dir}/results.json; plots beside it")
    for outcome in failed:
        console.print(f"[red]{outcome.status}[/] {outcome.unit.name}: {outcome.detail}")
    if cfg.report_only:
        todo = [unit for unit in to_run if not unit.done.exists()]
        console.print(
            f"report only: {len(covered)} of {len(units)} units need not run (their results are in "
            f"{cfg.ledger_dir}), {len(todo)} still to run"
        )
    return 2 if failed else 0


def keep(cfg: ExperimentConfig, paths: list[Path], what: str) -> None:
    """Commit new ledger paths at once when the config asks (`commit_results`)."""
    if paths and cfg.commit_results:
        commit(paths, f"ledger ({cfg.scale}): {what}")


if __name__ == "__main__":
    sys.exit(main())
