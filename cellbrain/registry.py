"""Name -> implementation registries for names written in YAML files and on the command line."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Generic, TypeVar

from .errors import UnknownNameError

T = TypeVar("T")


def check_name(kind: str, name: object) -> None:
    """``ValueError`` unless ``name`` can be written in YAML and after ``--policy`` as it is: a
    non-empty string without spaces, and without ``:`` (``gym:FILE`` names a file)."""
    if not isinstance(name, str) or not name or any(c.isspace() or c == ":" for c in name):
        raise ValueError(
            f"a {kind} name must be a non-empty string without spaces or ':' (it is written in "
            f"YAML files and on the command line), found {name!r}"
        )


def summary(doc: str | None) -> str:
    """The first line of a docstring that says something ('' for none): a registered name's help."""
    return next((line.strip() for line in (doc or "").splitlines() if line.strip()), "")


class Registry(Generic[T]):
    """Maps names to factories; an unknown name lists the valid ones and suggests the closest."""

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self._items: dict[str, T] = {}

    def register(self, name: str) -> Callable[[T], T]:
        """Decorator registering ``item`` under ``name`` (a name can be registered once)."""

        check_name(self.kind, name)

        def add(item: T) -> T:
            if name in self._items:
                raise ValueError(f"{self.kind} {name!r} is already registered")
            self._items[name] = item
            return item

        return add

    def get(self, name: str) -> T:
        """The item registered as ``name`` (``UnknownNameError`` with a suggestion if none)."""
        try:
            return self._items[name]
        except KeyError:
            raise UnknownNameError(self.kind, name, self._items) from None

    def unregister(self, name: str) -> None:
        """Forget ``name`` (nothing happens if it is not registered)."""
        self._items.pop(name, None)

    def names(self) -> list[str]:
        """Registered names, sorted."""
        return sorted(self._items)

    def __contains__(self, name: object) -> bool:
        return name in self._items

    def __iter__(self) -> Iterator[str]:
        return iter(self.names())
