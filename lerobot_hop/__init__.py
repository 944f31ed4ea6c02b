"""lerobot-hop: HOP (Hand-Object interaction Pretraining) for LeRobot.

Importing the package registers the ``hop`` policy type (with its processor step) and the
``hop_grasp_lift`` / ``hop_lift_throw`` / ``hop_open_cabinet`` env types and gym ids. Only the
configuration modules are imported here; models, envs and MuJoCo scenes load when used.
"""

from lerobot_hop.envs import configs as _env_configs  # noqa: F401  (registers env types, gym ids)
from lerobot_hop.policies import hop as _hop_policy  # noqa: F401  (registers the `hop` policy type)
