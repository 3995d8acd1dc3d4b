"""A faster constructor for frozen dataclasses with many fields (the flight plan's)."""

from __future__ import annotations

import dataclasses
from typing import Any


def storing_init(cls: type) -> type:
    """Give a frozen dataclass an ``__init__`` that stores its fields into ``__dict__``.

    The generated ``__init__`` of a frozen dataclass calls ``object.__setattr__`` once per
    field, which for :class:`FlightPlan`'s 27 fields was a fair share of a plan's cost. The
    replacement has the same signature (every field, required, in declaration order), so no
    field can go missing; it needs a class without defaults or ``__post_init__``.
    """
    fields = dataclasses.fields(cls)
    if any(f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING
           for f in fields) or hasattr(cls, "__post_init__"):
        raise TypeError(f"{cls.__name__}: storing_init needs required fields only")
    names = [f.name for f in fields]
    source = (
        f"def __init__(self, {', '.join(names)}):\n    d = self.__dict__\n"
        + "".join(f"    d[{name!r}] = {name}\n" for name in names)
    )
    namespace: dict[str, Any] = {}
    exec(source, {}, namespace)  # noqa: S102 (the source is built from field names only)
    init = namespace["__init__"]
    init.__qualname__ = f"{cls.__qualname__}.__init__"
    init.__doc__ = f"Build a {cls.__name__} from all its fields (see the class)."
    cls.__init__ = init  # type: ignore[misc]
    return cls
