"""A job's report: summary JSON and three plots (tracking-error histogram, keep rate per clip,
interaction fidelity: contact frames preserved per finger and the robot tip distance during contact)."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import numpy as np
import pandas as pd

from lerobot_hop.retarget.contact import FINGERS, ContactConfig, ContactTrace, contact_summary


def summarize(
    attempts: pd.DataFrame,
    clip_errors: dict[int, tuple[str, str]],
    num_clips: int,
    kept_errors: np.ndarray,
    max_error: float,
    kept_contacts: ContactTrace,
    contact: ContactConfig,
) -> dict:
    """attempts: one row per attempt (all clips that ran); clip_errors: clip index -> (id, error);
    kept_errors: every fingertip, per-step tracking error of the exported episodes (m);
    kept_contacts: their contact traces, concatenated (the interaction-fidelity keys)."""
    kept = int(attempts["kept"].sum()) if len(attempts) else 0
    per_clip = []
    for index, group in attempts.groupby("clip_index") if len(attempts) else []:
        per_clip.append(
            {
                "clip_index": int(index),
                "clip_id": str(group["clip_id"].iloc[0]),
                "attempts": len(group),
                "kept": int(group["kept"].sum()),
                "keep_rate": float(group["kept"].mean()),
            }
        )
    errors = kept_errors.reshape(-1)
    return {
        "clips": num_clips,
        "clips_retargeted": len(per_clip),
        "clips_failed": [
            {"clip_index": i, "clip_id": c, "error": e} for i, (c, e) in sorted(clip_errors.items())
        ],
        "clips_with_episodes": sum(1 for c in per_clip if c["kept"]),
        "attempts": len(attempts),
        "kept": kept,
        "keep_rate": kept / len(attempts) if len(attempts) else 0.0,
        "prune_reasons": dict(Counter(attempts["reason"])) if len(attempts) else {},
        "max_error_threshold_m": max_error,
        "kept_tracking_error_m": {
            "median": float(np.median(errors)) if errors.size else None,
            "p95": float(np.percentile(errors, 95)) if errors.size else None,
            "max": float(errors.max()) if errors.size else None,
        },
        **contact_summary(kept_contacts, contact),
        "per_clip": per_clip,
    }


def write_report(
    summary: dict, attempts: pd.DataFrame, kept_errors: np.ndarray, kept_contacts: ContactTrace, out: Path
) -> list[Path]:
    """summary.json, tracking_error_hist.png, keep_rate_per_clip.png, contact_preserved.png in `out`."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    paths = [
        out / "summary.json",
        out / "tracking_error_hist.png",
        out / "keep_rate_per_clip.png",
        out / "contact_preserved.png",
    ]
    paths[0].write_text(json.dumps(summary, indent=2))

    fig, ax = plt.subplots(figsize=(6, 3.5))
    if len(attempts):
        worst = attempts["max_error"].to_numpy() * 100
        bins = np.linspace(0, max(worst.max(), summary["max_error_threshold_m"] * 100) * 1.05, 40)
        ax.hist(worst, bins=bins, alpha=0.6, label="worst keypoint per attempt (until pruned)")
    if kept_errors.size:
        ax.hist(kept_errors.reshape(-1) * 100, bins=40, alpha=0.6, label="kept: every keypoint and step")
    ax.axvline(summary["max_error_threshold_m"] * 100, color="k", ls="--", label="threshold")
    ax.set_xlabel("tracking error (cm)")
    ax.set_ylabel("count")
    ax.set_yscale("log")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(paths[1], dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(max(4, 0.25 * len(summary["per_clip"])), 3))
    rates = [c["keep_rate"] for c in summary["per_clip"]]
    ax.bar([c["clip_index"] for c in summary["per_clip"]], rates)
    ax.set_xlabel("clip index")
    ax.set_ylabel("keep rate")
    ax.set_ylim(0, 1)
    ax.set_title(f"kept {summary['kept']} / {summary['attempts']} attempts")
    fig.tight_layout()
    fig.savefig(paths[2], dpi=110)
    plt.close(fig)

    fig, (bars, hist) = plt.subplots(1, 2, figsize=(9, 3.5))
    names = ["overall", *FINGERS]
    shares = [summary["contact_preserved"][n] for n in names]
    bars.bar(names, [0.0 if s is None else s for s in shares])  # no contact frames: no bar
    for i, n in enumerate(names):
        bars.text(i, 0.02, f"{summary['contact_frames'][n]} fr", ha="center", fontsize=7, color="w")
    bars.set_ylim(0, 1)
    bars.set_ylabel("human contact frames preserved")
    bars.set_title("kept episodes", fontsize=9)
    touching = kept_contacts.human_distance < summary["human_threshold_m"]
    if touching.any():
        hist.hist(kept_contacts.robot_distance[touching] * 100, bins=40, alpha=0.7, label="robot tip")
        hist.hist(kept_contacts.human_distance[touching] * 100, bins=40, alpha=0.5, label="human tip")
    else:
        hist.text(0.5, 0.5, "no human contact frames", ha="center", transform=hist.transAxes)
        hist.set_xlim(0, 3)
    hist.axvline(summary["robot_threshold_m"] * 100, color="k", ls="--", label="preserved below")
    hist.set_xlabel("tip distance to the object during human contact (cm)")
    hist.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(paths[3], dpi=110)
    plt.close(fig)
    return paths
