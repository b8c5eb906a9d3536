"""A small name -> factory registry with errors that list the valid names."""

from __future__ import annotations

from collections.abc import Callable
from typing import Generic, TypeVar

from problems.errors import ConfigError

T = TypeVar("T")


class Registry(Generic[T]):
    """Factories registered under names, looked up with a helpful error.

    Parameters
    ----------
    kind
        What the registry holds, for error messages ("robot", "path", ...).
    """

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self._factories: dict[str, Callable[..., T]] = {}
        self._help: dict[str, str] = {}

    def register(self, name: str, factory: Callable[..., T], help: str = "") -> None:
        if name in self._factories:
            raise ValueError(f"{self.kind} {name!r} is registered twice")
        self._factories[name] = factory
        self._help[name] = help

    def names(self) -> list[str]:
        """Registered names, sorted."""
        return sorted(self._factories)

    def describe(self, name: str) -> str:
        """One-line description given at registration."""
        return self._help[self._check(name)]

    def _check(self, name: str) -> str:
        if name not in self._factories:
            valid = ", ".join(self.names())
            raise ConfigError(f"unknown {self.kind} {name!r}; valid names: {valid}")
        return name

    def load(self, name: str, **params: object) -> T:
        """Build the object registered under ``name`` with ``params``."""
        factory = self._factories[self._check(name)]
        try:
            return factory(**params)
        except TypeError as exc:
            # A misspelt keyword is a user error; name the parameters the factory takes.
            if "unexpected keyword" in str(exc) or "got an unexpected" in str(exc):
                raise ConfigError(f"{self.kind} {name!r}: {exc}") from None
            raise
