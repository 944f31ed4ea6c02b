"""`lerobot-train` with HOP's CPU settings: same flags, same checkpoints.

    python -m lerobot_hop.policies.hop.train --policy.type=hop --dataset.repo_id=... --dataset.root=...

It runs LeRobot's own `lerobot-train` in a process that keeps freed memory (`keep_freed_memory`),
with batches from `fast_reader`'s batched window gathers (LeRobot's reader is slower than the model
here) through the public extension point the running LeRobot has:

- the training-dataset hook of docs/upstream/training_dataset_hook.patch (`HOPConfig.wrap_training_dataset`);
- else, on LeRobot >= 0.7, its dataset-reader registry: `--dataset.root` is swapped for a
  `windowed_storage` view of the same files;
- else (LeRobot 0.6) LeRobot's reader, with a one-line warning.

The bf16 training autocast is the policy's own (`--policy.train_precision`), so plain lerobot-train
has it too.
"""

import ctypes
import logging
import sys

import lerobot
import lerobot.datasets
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


def with_windowed_view(args: list[str]) -> list[str]:
    """lerobot-train flags with `--dataset.root=DIR` replaced by DIR's `hop_windows` view (LeRobot >= 0.7)."""
    from lerobot_hop.policies.hop import windowed_storage

    out = list(args)
    for i, arg in enumerate(out):
        if arg.startswith("--dataset.root="):
            out[i] = f"--dataset.root={windowed_storage.windowed_view(arg.split('=', 1)[1])}"
        elif arg == "--dataset.root" and i + 1 < len(out):
            out[i + 1] = str(windowed_storage.windowed_view(out[i + 1]))
        else:
            continue
        return out
    raise ValueError("no --dataset.root")


def main() -> None:
    args = sys.argv[1:]
    if fast_reader.lerobot_train_wraps_datasets() or "--resume=true" in args:
        pass  # the hook serves the batches; a resumed run keeps its recorded dataset root
    elif hasattr(lerobot.datasets, "register_dataset_reader"):
        try:
            sys.argv = [sys.argv[0], *with_windowed_view(args)]
        except (ValueError, OSError) as error:
            logging.warning(f"hop train: LeRobot's reader serves the batches ({error}).")
    else:
        logging.warning(
            f"hop train: LeRobot {lerobot.__version__} has no training-dataset hook, so batches come from "
            "LeRobot's reader (see docs/upstream/training_dataset_hook.md for the patch and its speed-up)."
        )
    if not keep_freed_memory():
        logging.warning("hop train: could not raise glibc's malloc thresholds; training runs slower.")
    lerobot_train.main()


if __name__ == "__main__":
    main()
