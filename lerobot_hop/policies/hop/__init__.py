"""The ``hop`` policy type (LeRobot layout: configuration_hop, modeling_hop, processor_hop).

LeRobot resolves the sibling ``modeling_hop`` and ``processor_hop`` modules by name; the processor
module is imported here as well because it registers a processor step that saved pipelines name.
On LeRobot >= 0.7 the batched window reader is registered as the reader of ``hop_windows`` dataset
views (``windowed_storage``), so any LeRobot process with this plugin can read them.
"""

import lerobot.datasets

from .configuration_hop import HOPConfig
from .processor_hop import JointLimitsProcessorStep

if hasattr(lerobot.datasets, "register_dataset_reader"):
    from . import windowed_storage

    windowed_storage.register()

__all__ = ["HOPConfig", "JointLimitsProcessorStep"]
