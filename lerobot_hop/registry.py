"""One place that imports every module whose import registers something with LeRobot.

Each entry is imported when present, so the package stays importable while a subsystem is absent.
"""

import importlib

REGISTERING_MODULES = (
    "lerobot_hop.policies.hop.configuration_hop",
    "lerobot_hop.envs.configs",
)


def register_all() -> None:
    for name in REGISTERING_MODULES:
        try:
            importlib.import_module(name)
        except ModuleNotFoundError as error:
            if error.name is None or not name.startswith(error.name):
                raise
