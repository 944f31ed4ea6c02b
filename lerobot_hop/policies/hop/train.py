"""`lerobot-train` at HOP's pace on a CPU: same flags, same checkpoints.

    python -m lerobot_hop.policies.hop.train --policy.type=hop --dataset.repo_id=... --dataset.root=...

On top of lerobot-train it serves batches from `fast_reader.WindowedDataset` (LeRobot's reader is
slower than the model here) and keeps freed memory in the process (`keep_freed_memory`). The bf16
training autocast is the policy's own (`--policy.train_precision`), so plain lerobot-train has it too.
"""

import ctypes
import logging
import sys

from lerobot.scripts import lerobot_train

from lerobot_hop.policies.hop import fast_reader

_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3  # glibc malloc.h
_KEEP_BYTES = 1 << 30


def keep_freed_memory() -> bool:
    """Stop glibc from handing large freed blocks back to the kernel (Linux only).

    A HOP step allocates and frees activations of tens of MB; glibc serves each from fresh mmap'd,
    page-faulted memory (its mmap threshold tops out at 32 MB), which costs ~25% of a CPU training
    step. Raising the mmap and trim thresholds lets the next step reuse the heap. Returns whether
    the thresholds were set.
    """
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL("libc.so.6")
    except OSError:
        return False
    return all(libc.mallopt(option, _KEEP_BYTES) for option in (_M_MMAP_THRESHOLD, _M_TRIM_THRESHOLD))


def main() -> None:
    fast_reader.install()
    if not keep_freed_memory():
        logging.warning("hop train: could not raise glibc's malloc thresholds; training runs slower.")
    lerobot_train.main()


if __name__ == "__main__":
    main()
