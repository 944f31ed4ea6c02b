"""The ``hop`` policy type (LeRobot layout: configuration_hop, modeling_hop, processor_hop).

Only the configuration is imported here: LeRobot resolves the sibling ``modeling_hop`` and
``processor_hop`` modules by name when it needs them.
"""

from .configuration_hop import HOPConfig

__all__ = ["HOPConfig"]
