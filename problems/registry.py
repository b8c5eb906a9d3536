"""A small name -> factory registry with errors that list the valid names, and the
checks of the parameters a factory is given against what it declares."""

from __future__ import annotations

import ast
import difflib
import inspect
import numbers
import re
from collections.abc import Callable
from typing import Any, Generic, TypeVar

import numpy as np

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
            valid = self.names()
            raise ConfigError(
                f"unknown {self.kind} {name!r}{suggestion(str(name), valid)}; "
                f"valid names: {', '.join(valid)}"
            )
        return name

    def factory(self, name: str) -> Callable[..., T]:
        """The factory registered under ``name`` (ConfigError for an unknown name)."""
        return self._factories[self._check(name)]

    def parameter_problems(
        self, name: str, params: dict[str, Any], taken=()
    ) -> list[tuple[str, str]]:
        """(parameter, message) for each of ``params`` the factory of ``name`` would
        refuse: a name it does not take, or a type it does not declare (see
        :func:`parameter_problems`; ``taken``: the names the caller passes itself)."""
        what = f"{self.kind} {name!r}"
        return parameter_problems(what, self.factory(name), params, taken)

    def load(self, name: str, **params: object) -> T:
        """Build the object registered under ``name`` with ``params``.

        Raises
        ------
        ConfigError
            For an unknown name, a parameter the factory does not take, or one whose
            type is not the one it declares (a string or a boolean for a number).
        """
        factory = self._factories[self._check(name)]
        what = f"{self.kind} {name!r}"
        wrong = type_problems(factory, params)
        if wrong:
            raise ConfigError("; ".join(f"{what}: {key} {message}" for key, message in wrong))
        try:
            return factory(**params)
        except TypeError as exc:
            # A misspelt keyword is a user error; name the parameters the factory takes.
            message = unknown_keyword(f"{self.kind} {name!r}", factory, params, exc)
            if message:
                raise ConfigError(message) from None
            raise


def suggestion(word: str, valid) -> str:
    """ " (did you mean 'x'?)" when ``word`` is close to one of ``valid``, else ""."""
    close = difflib.get_close_matches(word, list(valid), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


_UNKNOWN = re.compile(
    r"unknown (?P<what>[\w -]+?) (?P<value>'[^']*'|\"[^\"]*\")(?P<hint> \(did you mean)?"
    r"(?P<rest>; valid [\w -]+: (?P<valid>[^;]+))"
)


def with_suggestion(message: str) -> str:
    """``message`` with a "did you mean" after the unknown value of an ``unknown <what>
    'value'; valid <whats>: a, b, c`` error that has none (the constructors' style), so
    that every such error suggests the close valid name."""
    found = _UNKNOWN.search(message)
    if not found or found.group("hint"):
        return message
    value = ast.literal_eval(found.group("value"))
    valid = [v.strip() for v in found.group("valid").split(",")]
    hint = suggestion(value, valid)
    if not hint:
        return message
    at = found.end("value")
    return message[:at] + hint + message[at:]


#: What a declared type (an annotation's names, or a default's type) asks of a value:
#: the kind's check and how its message says it.
_KINDS: dict[str, tuple[Callable[[Any], bool], str]] = {
    "number": (
        lambda v: isinstance(v, numbers.Real) and not isinstance(v, bool | np.bool_),
        "a number",
    ),
    "bool": (lambda v: isinstance(v, bool | np.bool_), "true or false"),
    "str": (lambda v: isinstance(v, str), "a string"),
    "table": (lambda v: isinstance(v, dict), "a table"),
}
_NAMES = {"float": "number", "int": "number", "bool": "bool", "str": "str", "dict": "table"}


def _declared_kind(parameter: inspect.Parameter) -> str | None:
    """The kind a factory's parameter declares: "number", "bool", "str", "table", or
    None (anything else, or undeclared); from its annotation (text under ``from __future__ import
    annotations``, or a type), else from its default's type."""
    annotation = parameter.annotation
    if annotation is not inspect.Parameter.empty:
        text = annotation if isinstance(annotation, str) else inspect.formatannotation(annotation)
        text = re.sub(r"^(typing\.)?Optional\[(.*)\]$", r"\2 | None", text.strip())
        names = {part.strip().removeprefix("typing.") for part in text.split("|")} - {"None"}
        kinds = {_NAMES.get(part) for part in names}
        return kinds.pop() if len(kinds) == 1 and None not in kinds else None
    default = parameter.default
    if default is inspect.Parameter.empty or default is None:
        return None
    return _NAMES.get(type(default).__name__)


def declared_kinds(factory: Callable) -> dict[str, str]:
    """The keyword parameters of ``factory`` whose declared type is a number, a boolean,
    a string or a table: name -> kind (see :func:`type_problems`)."""
    try:
        signature = inspect.signature(factory)
    except (TypeError, ValueError):
        return {}
    kinds = (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)
    out = {}
    for parameter in signature.parameters.values():
        kind = _declared_kind(parameter) if parameter.kind in kinds else None
        if kind is not None:
            out[parameter.name] = kind
    return out


def type_problems(factory: Callable, params: dict[str, Any]) -> list[tuple[str, str]]:
    """(parameter, message) for each value of ``params`` that is not of the type the
    factory declares for it (its annotation, else its default's type): a string or a
    boolean where a number is meant, a number where a string or a boolean is, ... A
    parameter the factory does not declare, or declares otherwise, is left to it; None
    stands for "absent" and always passes.

    >>> type_problems(lambda kappa=6.0: None, {"kappa": "6"})
    [('kappa', "must be a number, got str '6'")]
    """
    declared = declared_kinds(factory)
    out = []
    for name, value in params.items():
        kind = declared.get(name)
        if kind is None or value is None:
            continue
        accepts, wanted = _KINDS[kind]
        if not accepts(value):
            out.append((name, f"must be {wanted}, got {type(value).__name__} {value!r}"))
    return out


def keywords(factory: Callable) -> list[str]:
    """The keyword parameters ``factory`` takes (sorted; [] when it cannot be inspected)."""
    try:
        signature = inspect.signature(factory)
    except (TypeError, ValueError):
        return []
    kinds = (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)
    return sorted(p.name for p in signature.parameters.values() if p.kind in kinds)


def _takes_any_keyword(factory: Callable) -> bool:
    """Whether ``factory`` takes ``**kwargs`` (or cannot be inspected): then no name is
    unknown to it."""
    try:
        signature = inspect.signature(factory)
    except (TypeError, ValueError):
        return True
    return any(p.kind is inspect.Parameter.VAR_KEYWORD for p in signature.parameters.values())


def _unknown(what: str, factory: Callable, given, wrong: str) -> str:
    """The one-line error for a parameter ``wrong`` that ``factory`` does not take: a
    close match, and the valid ones (those not passed by the caller itself, ``given``)."""
    valid = [k for k in keywords(factory) if (k not in given or k == wrong) and k != wrong]
    hint = suggestion(wrong, valid)
    listed = f"; valid parameters: {', '.join(valid)}" if valid else ""
    return f"{what}: unknown parameter {wrong!r}{hint}{listed}"


def unknown_keyword(what: str, factory: Callable, given: dict, exc: TypeError) -> str:
    """The one-line error for a parameter ``factory`` does not take ("" when ``exc`` is
    not about an unexpected keyword): the parameter, a close match, and the valid ones
    (those not passed by the caller itself)."""
    found = re.search(r"unexpected keyword argument '(\w+)'", str(exc))
    return _unknown(what, factory, given, found.group(1)) if found else ""


def parameter_problems(
    what: str, factory: Callable, params: dict[str, Any], taken=()
) -> list[tuple[str, str]]:
    """(parameter, message) for each of ``params`` that ``factory`` would refuse before
    it could check the value itself: a name it does not take (with a "did you mean"
    and the valid names; ``taken``: the names the caller passes itself), and a value
    whose type is not the one it declares (:func:`type_problems`). [] when all pass.

    ``what`` names the factory in the messages of unknown names ("scheme 'x'").
    """
    out = []
    if not _takes_any_keyword(factory):
        accepted = set(keywords(factory)) - set(taken)
        out += [(k, _unknown(what, factory, taken, k)) for k in params if k not in accepted]
    unknown = {name for name, _ in out}
    out += type_problems(factory, {k: v for k, v in params.items() if k not in unknown})
    return out
