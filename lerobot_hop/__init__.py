"""lerobot-hop: HOP (Hand-Object interaction Pretraining) for LeRobot.

Importing the package registers the ``hop`` policy type (with its processor step) and the
``hop_grasp_lift`` / ``hop_lift_throw`` / ``hop_grasp_drop`` / ``hop_grasp_pour`` /
``hop_open_cabinet`` env types and gym ids. Only the configuration modules are imported here;
models, envs and MuJoCo scenes load when used.
"""

from importlib.util import find_spec

# Triton >= 3.7 (the CUDA torch wheels >= 2.12 bring it) exports its own LLVM symbols: imported after
# Mesa's software OpenGL (EGL or OSMesa, which load LLVM) made a context, it crashes the process;
# imported before, both work. torch and torchvision import it lazily, so import it first.
if find_spec("triton") is not None:
    import triton  # noqa: F401

from lerobot_hop.envs import configs as _env_configs  # noqa: F401  (registers env types, gym ids)
from lerobot_hop.policies import hop as _hop_policy  # noqa: F401  (registers the `hop` policy type)
