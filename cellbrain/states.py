"""State declarations: what a state is (moving, abortable, ...) and where it may go.

A state of a ``StateMachine`` is a method decorated with ``@state(...)``. The declarations
are checked when the class is created, as python-statemachine does: a transition to an
unknown state, a state that cannot be reached from the initial one, or an ``on_enter_x`` /
``on_exit_x`` / ``on_resume_x`` hook for no state ``x`` raise ``MachineDefinitionError`` at import.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, replace
from typing import Any, TypeVar

from .errors import MachineDefinitionError

F = TypeVar("F", bound=Callable[..., Any])
SPEC_ATTR = "__cellbrain_state__"
HOOK_PREFIXES = ("on_enter_", "on_exit_", "on_resume_")


@dataclass(frozen=True)
class StateSpec:
    """A state's declaration; the built-in rules read these attributes, never state names.

    ``moving``: the arm is carrying out a fetch; ``abortable``: a refusal or another request
    stops the fetch; ``takes_requests``: the machine may start a fetch now; ``approaching``:
    heading to the handover, so a side change re-targets it; ``interrupts``: entered from any
    state (a protective stop) and left back to the state it interrupted; ``to``: the states
    it may go to; ``initial``: where the machine starts. ``between=(a, b)`` inserts the state
    into the built-in transition ``a -> b``: when the machine would go from ``a`` to ``b`` it
    enters this state instead, and ``StateMachine.proceed()`` then takes it on to ``b`` with
    the plan ``a`` had made (neither ``a`` nor ``b`` is re-declared); it may go wherever ``a``
    may (a refusal, a failure). ``reached_from=(a, ...)`` adds this state to the ``to=`` of
    each named state, so that a new state can be entered from a built-in one without
    re-declaring it.
    """

    name: str
    to: tuple[str, ...] = ()
    initial: bool = False
    moving: bool = False
    abortable: bool = False
    takes_requests: bool = False
    approaching: bool = False
    interrupts: bool = False
    between: tuple[str, str] | None = None
    reached_from: tuple[str, ...] = ()
    doc: str = ""


def state(
    *,
    to: Iterable[str] = (),
    initial: bool = False,
    moving: bool = False,
    abortable: bool = False,
    takes_requests: bool = False,
    approaching: bool = False,
    interrupts: bool = False,
    between: tuple[str, str] | None = None,
    reached_from: Iterable[str] = (),
) -> Callable[[F], F]:
    """Declare the decorated method ``name(self, inp)`` a state named after it."""

    def mark(method: F) -> F:
        doc = (method.__doc__ or "").strip().splitlines()
        spec = StateSpec(
            name=method.__name__,
            to=tuple(to),
            initial=initial,
            moving=moving,
            abortable=abortable,
            takes_requests=takes_requests,
            approaching=approaching,
            interrupts=interrupts,
            between=tuple(between) if between is not None else None,  # type: ignore[arg-type]
            reached_from=tuple(reached_from),
            doc=doc[0] if doc else "",
        )
        setattr(method, SPEC_ATTR, spec)
        return method

    return mark


def collect(cls: type, inherited: Mapping[str, StateSpec]) -> dict[str, StateSpec]:
    """The states of ``cls``: its parents' (an undecorated override keeps the declaration) and its own."""
    specs = dict(inherited)
    for name, value in vars(cls).items():
        spec = getattr(value, SPEC_ATTR, None)
        if isinstance(spec, StateSpec):
            specs[name] = replace(spec, name=name)
        elif name in specs and not callable(value):
            raise MachineDefinitionError(f"{cls.__name__}.{name} hides the state {name!r} with a non-method")
    for spec in list(specs.values()):
        unknown = [n for n in spec.reached_from if n not in specs]
        if unknown:
            raise MachineDefinitionError(
                f"{cls.__name__}.{spec.name} is declared reached_from unknown state(s) "
                f"{', '.join(map(repr, unknown))}; states: {', '.join(sorted(specs))}"
            )
        for source in spec.reached_from:
            if spec.name not in specs[source].to:
                specs[source] = replace(specs[source], to=(*specs[source].to, spec.name))
    for spec in list(specs.values()):
        if spec.between is None:
            continue
        source, target = spec.between
        if source not in specs or target not in specs:
            unknown = [n for n in (source, target) if n not in specs]
            raise MachineDefinitionError(
                f"{cls.__name__}.{spec.name} is declared between unknown state(s) "
                f"{', '.join(map(repr, unknown))}; states: {', '.join(sorted(specs))}"
            )
        if target not in specs[source].to:
            raise MachineDefinitionError(
                f"{cls.__name__}.{spec.name} is declared between {source!r} and {target!r}, "
                f"but {source!r} never goes to {target!r} (its to=: {', '.join(specs[source].to)})"
            )
        onward = tuple(t for t in specs[source].to if t not in (*spec.to, spec.name))
        specs[spec.name] = replace(spec, to=(*spec.to, *onward))  # where the source may go
        if spec.name not in specs[source].to:
            specs[source] = replace(specs[source], to=(*specs[source].to, spec.name))
    validate(cls.__name__, specs, vars(cls))
    return specs


def validate(owner: str, specs: Mapping[str, StateSpec], namespace: Mapping[str, Any]) -> None:
    """Raise ``MachineDefinitionError`` for the first broken promise of a machine definition."""
    initial = [s.name for s in specs.values() if s.initial]
    if len(initial) != 1:
        found = ", ".join(initial) or "none"
        raise MachineDefinitionError(f"{owner} needs exactly one initial state, found {found}")
    for spec in specs.values():
        unknown = [t for t in spec.to if t not in specs]
        if unknown:
            raise MachineDefinitionError(
                f"{owner}.{spec.name} may go to unknown state(s) {', '.join(map(repr, unknown))}; "
                f"states: {', '.join(sorted(specs))}"
            )
    reached = {initial[0]}
    frontier = [initial[0]]
    while frontier:
        for target in specs[frontier.pop()].to:
            if target not in reached:
                reached.add(target)
                frontier.append(target)
    reached |= {s.name for s in specs.values() if s.interrupts}
    # a state this class declares must be reachable; one it inherits may be left unused (a
    # subclass that re-declares ``idle`` without ``preparing`` simply never prepares)
    unreachable = sorted(n for n in set(specs) - reached if n in namespace)
    if unreachable:
        raise MachineDefinitionError(
            f"{owner} has states no transition reaches from {initial[0]!r}: {', '.join(unreachable)} "
            f"(add them to some state's to=...)"
        )
    for name in namespace:
        for prefix in HOOK_PREFIXES:
            if name.startswith(prefix) and name[len(prefix) :] not in specs:
                raise MachineDefinitionError(
                    f"{owner}.{name} is a hook for no state {name[len(prefix) :]!r}; "
                    f"states: {', '.join(sorted(specs))}"
                )


def allowed(specs: Mapping[str, StateSpec], source: str, target: str) -> bool:
    """May the machine go from ``source`` to ``target``?"""
    src, dst = specs[source], specs[target]
    return target in src.to or dst.interrupts or src.interrupts or source == target
