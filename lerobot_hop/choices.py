"""Command-line choices: string Enums that the commands' draccus configs parse, show and check by value.

    class Arm(Choice):
        hop = "hop"
        scratch = "scratch"

    arms: list[Arm] = field(default_factory=lambda: [Arm.hop], metadata=listed(Arm, many=True))

`--help` then shows `--arms [{hop,scratch},...]` and the default by value, and a value that is not a
choice fails with the field, the value and the choices. Imports nothing of ours.
"""

from __future__ import annotations

import enum


class _ChoiceType(enum.EnumType):
    def __getitem__(cls, name):
        try:
            return super().__getitem__(name)
        except KeyError:  # draccus looks a value up by name after by value: name the choices
            raise KeyError(f"{name!r} is not one of {cls.values()}") from None


class Choice(enum.StrEnum, metaclass=_ChoiceType):
    """A choice: a str (so it keys dicts, joins paths and formats as its value) shown as its value."""

    def __repr__(self) -> str:
        return self.value

    @classmethod
    def values(cls) -> list[str]:
        return [choice.value for choice in cls]

    @classmethod
    def _missing_(cls, value):
        raise ValueError(f"{value!r} is not one of {cls.values()}")


def listed(choice: type[Choice], many: bool = False) -> dict:
    """Field metadata that shows a choice's values in `--help`: `{a,b}`, or `[{a,b},...]` for a list."""
    values = "{" + ",".join(choice.values()) + "}"
    return {"custom_args": {"metavar": f"[{values},...]" if many else values}}
