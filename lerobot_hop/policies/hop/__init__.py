"""The ``hop`` policy type (LeRobot layout: configuration_hop, modeling_hop, processor_hop).

LeRobot resolves the sibling ``modeling_hop`` and ``processor_hop`` modules by name; the processor
module is imported here as well because it registers a processor step that saved pipelines name.
"""

from .configuration_hop import HOPConfig
from .processor_hop import JointLimitsProcessorStep

__all__ = ["HOPConfig", "JointLimitsProcessorStep"]
