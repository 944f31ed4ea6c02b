"""LeRobot plugin entry point.

LeRobot imports every installed distribution whose name starts with ``lerobot_policy_``; importing
this shim registers lerobot-hop's policy type (``hop``) and env types (``hop_*``).
"""

import lerobot_hop  # noqa: F401  (registration happens on import)
