"""lerobot-hop: HOP (Hand-Object interaction Pretraining) for LeRobot.

Importing the package registers the ``hop`` policy type and the ``hop_*`` env types with LeRobot.
"""

from lerobot_hop import registry

registry.register_all()
