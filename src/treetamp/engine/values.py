"""Python values as PDDL objects: one name per value, unhashable values (numpy arrays) too.

Hashable values are the same object when they are equal (PDDLStream's rule); unhashable
ones when they are the same Python object. The table keeps every value alive, so an id is
never reused for another value while the table exists.
"""
from __future__ import annotations

import re
from typing import Any, Hashable

_NAME = re.compile(r"[a-z][a-z0-9_\-]*\Z")


class ValueTable:
    def __init__(self) -> None:
        self._by_key: dict[Hashable, str] = {}
        self._values: dict[str, Any] = {}

    @staticmethod
    def _key(value: Any) -> Hashable:
        try:
            hash(value)
        except TypeError:
            return ("#id", id(value))
        return (type(value).__name__ if isinstance(value, (bool, int, float, str)) else "#h", value)

    def name(self, value: Any) -> str:
        """The object name of `value`, made on first sight.

        A string that is a PDDL name (case ignored, as PDDL does) keeps it: goals may then
        name it in text; anything else becomes v0, v1, ...
        """
        key = self._key(value)
        got = self._by_key.get(key)
        if got is not None:
            return got
        name = None
        if isinstance(value, str) and _NAME.match(value.lower()) and value.lower() not in self._values:
            name = value.lower()
        if name is None:
            name = f"v{len(self._values)}"
            while name in self._values:
                name = f"v{len(self._values)}_{len(name)}"
        self._by_key[key] = name
        self._values[name] = value
        return name

    def bind(self, name: str, value: Any) -> None:
        """Give `value` a fixed name (a domain constant)."""
        self._by_key.setdefault(self._key(value), name)
        self._values[name] = value

    def known(self, value: Any) -> str | None:
        return self._by_key.get(self._key(value))

    def value(self, name: str) -> Any:
        return self._values[name]

    def __contains__(self, name: str) -> bool:
        return name in self._values

    def names(self) -> list[str]:
        return list(self._values)
