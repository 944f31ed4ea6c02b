"""`make demo`: the retargeting job on the embedded synthetic clips (no downloads, ~2 min on 2 cores).

Writes a LeRobotDataset, summary.json and plots under outputs/demo/retarget and prints where. Any
`hop-retarget` flag may follow and overrides the demo's settings, e.g.
`python -m lerobot_hop.demo --clips.num=64 --attempts=16`. Rerunning resumes (or reuses) the job.
"""

from __future__ import annotations

import sys

from lerobot_hop.retarget.run import main

DEMO_ARGS = [
    "--clips.source=synthetic",
    "--clips.num=16",
    "--attempts=4",
    "--chunk_size=2",
    "--output_dir=outputs/demo/retarget",
    "--repo_id=local/hop_demo",
]

if __name__ == "__main__":
    sys.exit(main(DEMO_ARGS + sys.argv[1:]))
