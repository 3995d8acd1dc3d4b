"""Option sets as string enums: one definition, one validation, the old strings accepted.

Each option set is a :class:`enum.StrEnum`; its members compare equal to their strings, so
``FlightSettings(update="paper")`` and ``FlightSettings(update=Update.PAPER)`` are the same
setting, ``settings.update == "paper"`` stays true, and JSON sees the plain string.
"""

from __future__ import annotations

from enum import StrEnum
from typing import Self

from pinhop.errors import ConfigurationError


class Option(StrEnum):
    """Base of pinhop's option sets: :meth:`parse` validates with a one-line error."""

    @classmethod
    def parse(cls, value: object, name: str) -> Self:
        """The member for ``value`` (a member or its string).

        Raises:
            ConfigurationError: ``value`` is none of the options; the message names ``name``
                and lists the choices.
        """
        try:
            return cls(value)  # type: ignore[arg-type]  # a wrong type is a ValueError too
        except ValueError:
            choices = ", ".join(repr(m.value) for m in cls)
            raise ConfigurationError(f"{name} must be one of {choices}, got {value!r}") from None
