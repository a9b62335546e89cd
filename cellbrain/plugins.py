"""Plugins: a Python module, by file path or import name, that extends a cell.

A plugin module may define any of these names (others are ignored, as pytest does with
conftest files):

- ``rules``: a list of Experta rules, or a mapping name -> rule; a rule with a built-in's
  name replaces it (write them with ``cellbrain.experta`` and ``cellbrain.facts``);
- ``machine``: a ``cellbrain.StateMachine`` subclass the cell runs;
- ``policies``: a mapping name -> factory; the factory is called with ``flags=``,
  ``rules=`` and keyword context (``target=``, ...) and returns an object with ``name``,
  ``anticipates_first`` and ``candidates(*, delivered, rejected, stock, **context)``
  returning ``cellbrain.Candidate``s;
- ``conditions``: a list of ``cellbrain.Condition`` (new YAML ``when:`` keys);
- ``perception``: a mapping name -> factory of a perception source; in the pybullet cell it
  is called with ``world=``, ``operator=``, ``oracle=`` (the ground-truth source) and ``rng=``;
- ``palette``: a mapping colour name -> (r, g, b) in 0..1, for inventory names that are not
  in ``cellbrain.vision.palette.NAMED_COLOURS`` (parts, tools, ...).

``cellbrain simulate --plugin PATH.py`` (repeatable) loads them; installed packages register
modules under the entry-point group ``cellbrain.plugins``.
"""

from __future__ import annotations

import ast
import contextlib
import importlib
import importlib.util
import sys
import traceback
from collections import Counter
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from pathlib import Path
from types import ModuleType
from typing import Any

from ._experta import Rule
from .conditions import CONDITIONS, Condition
from .errors import PluginError
from .files import why_not_readable
from .registry import check_name, summary

GROUP = "cellbrain.plugins"
NAMES = ("rules", "machine", "policies", "conditions", "perception")


@dataclass
class Plugin:
    """What one plugin module contributes, and where it came from."""

    name: str
    source: str
    rules: dict[str, Rule] = field(default_factory=dict)
    machine: type | None = None
    policies: dict[str, Callable[..., Any]] = field(default_factory=dict)
    conditions: list[Condition] = field(default_factory=list)
    perception: dict[str, Callable[..., Any]] = field(default_factory=dict)
    palette: dict[str, tuple[float, float, float]] = field(default_factory=dict)  # name -> RGB 0..1


def plugin_rules(plugins: Iterable[Plugin]) -> dict[str, Rule]:
    """The plugins' rules, in plugin order (a later plugin's rule of the same name wins)."""
    out: dict[str, Rule] = {}
    for p in plugins:
        out.update(p.rules)
    return out


def plugin_machine(plugins: Sequence[Plugin]) -> type | None:
    """The last plugin's state machine class, if any plugin has one."""
    return next((p.machine for p in reversed(plugins) if p.machine is not None), None)


def _import_file(path: Path) -> ModuleType:
    name = f"cellbrain_plugin_{path.stem}_{abs(hash(str(path.resolve()))) % 10**8}"
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise PluginError(f"{path}: not a Python file")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise
    return module


def _failure(where: str, exc: BaseException, path: Path | None) -> PluginError:
    """One line naming the file and line of a plugin that does not import."""
    if isinstance(exc, SyntaxError):
        return PluginError(f"{exc.filename}:{exc.lineno}:{exc.offset}: syntax error in plugin: {exc.msg}")
    line = ""
    frames = traceback.extract_tb(exc.__traceback__)
    mine = [f for f in frames if path is not None and Path(f.filename).resolve() == path.resolve()]
    if mine:
        line = f":{mine[-1].lineno}"
    if isinstance(exc, ModuleNotFoundError):
        return PluginError(f"{where}{line}: plugin imports {exc.name!r}, which is not installed")
    return PluginError(f"{where}{line}: plugin failed on import: {type(exc).__name__}: {exc}")


def _line_of(path: Path | None, name: str) -> str:
    if path is None:
        return ""
    try:
        tree = ast.parse(path.read_text(encoding="utf-8"))
    except (OSError, SyntaxError, UnicodeDecodeError):
        return ""
    for node in tree.body:
        targets = node.targets if isinstance(node, ast.Assign) else []
        if isinstance(node, (ast.AnnAssign, ast.FunctionDef, ast.ClassDef)):
            targets = [getattr(node, "target", None) or ast.Name(id=node.name)]  # type: ignore[union-attr]
        if any(isinstance(t, ast.Name) and t.id == name for t in targets):
            return f":{node.lineno}"
    return ""


def load_plugin(spec: str | Path) -> Plugin:
    """Import a plugin by file path (``x.py``) or module name; ``PluginError`` (one line) if broken."""
    text = str(spec)
    path = Path(text) if text.endswith(".py") or "/" in text else None
    try:
        if path is not None:
            if not path.is_file():
                raise PluginError(f"plugin file {path} {why_not_readable(path)} (give a plugin's .py file)")
            module = _import_file(path)
        else:
            module = importlib.import_module(text)
            file = getattr(module, "__file__", None)
            path = Path(file) if file else None
    except PluginError:
        raise
    except ModuleNotFoundError as exc:
        if path is None and exc.name == text:
            raise PluginError(f"no plugin module named {text!r} (give a file path ending in .py)") from None
        raise _failure(text, exc, path) from None
    except Exception as exc:  # a plugin's own bug: one line, no traceback
        raise _failure(text, exc, path) from None
    except (SystemExit, KeyboardInterrupt) as exc:  # a plugin may not end the program on import
        what = f"called sys.exit({exc.code!r})" if isinstance(exc, SystemExit) else "raised KeyboardInterrupt"
        raise PluginError(f"{text}: the plugin {what} while being imported; a plugin must not exit") from None
    return _collect(module, text, path)


def _collect(module: ModuleType, source: str, path: Path | None) -> Plugin:
    from .statemachine import StateMachine

    plugin = Plugin(name=module.__name__, source=source)

    def wrong(name: str, expected: str, found: object) -> PluginError:
        return PluginError(
            f"{source}{_line_of(path, name)}: '{name}' must be {expected}, found {type(found).__name__}"
        )

    rules = getattr(module, "rules", None)
    if rules is not None:
        items: list[tuple[str, Any]] | None = list(rules.items()) if isinstance(rules, Mapping) else None
        if items is None and isinstance(rules, Iterable) and not isinstance(rules, (str, bytes)):
            items = [(getattr(r, "__name__", f"plugin_rule_{i}"), r) for i, r in enumerate(rules)]
        if items is None or not all(isinstance(r, Rule) for _, r in items):
            raise wrong("rules", "a list of Experta rules (cellbrain.experta.Rule) or name -> rule", rules)
        plugin.rules = dict(items)
    machine = getattr(module, "machine", None)
    if machine is not None:
        if not (isinstance(machine, type) and issubclass(machine, StateMachine)):
            raise wrong("machine", "a cellbrain.StateMachine subclass", machine)
        plugin.machine = machine
    for name in ("policies", "perception"):
        value = getattr(module, name, None)
        if value is None:
            continue
        if not isinstance(value, Mapping) or not all(
            isinstance(k, str) and callable(v) for k, v in value.items()
        ):
            raise wrong(name, "a mapping name -> factory", value)
        for key in value:
            try:
                check_name("policy" if name == "policies" else "perception source", key)
            except ValueError as exc:
                raise PluginError(f"{source}{_line_of(path, name)}: '{name}': {exc}") from None
        setattr(plugin, name, dict(value))
    conditions = getattr(module, "conditions", None)
    if conditions is not None:
        if not isinstance(conditions, (list, tuple)) or not all(isinstance(c, Condition) for c in conditions):
            raise wrong("conditions", "a list of cellbrain.Condition", conditions)
        plugin.conditions = list(conditions)
    palette = getattr(module, "palette", None)
    if palette is not None:
        ok = isinstance(palette, Mapping) and all(
            isinstance(k, str)
            and isinstance(v, (list, tuple))
            and len(v) == 3
            and all(isinstance(x, (int, float)) and 0 <= x <= 1 for x in v)
            for k, v in palette.items()
        )
        if not ok:
            raise wrong("palette", "a mapping colour name -> (r, g, b) between 0 and 1", palette)
        plugin.palette = {k: (float(v[0]), float(v[1]), float(v[2])) for k, v in palette.items()}
    return plugin


def installed_plugins() -> list[Plugin]:
    """The plugins of installed packages (entry-point group ``cellbrain.plugins``)."""
    out = []
    for ep in sorted(entry_points(group=GROUP), key=lambda e: e.name):
        plugin = load_plugin(ep.value.split(":")[0])
        plugin.source = f"entry point {ep.name} ({ep.value})"
        out.append(plugin)
    return out


_ACTIVE: Counter[str] = Counter()  # plugin source -> how many activations hold it


def activate(plugins: Iterable[Plugin]) -> list[Plugin]:
    """Register the plugins' conditions and policies (again for the same source is a no-op).

    Each activation is counted; ``deactivate`` with the same plugins takes it back, and the
    names a plugin registered go when no activation holds it any more.
    """
    from .policies import POLICIES, POLICY_HELP, POLICY_SOURCES

    plugins = list(plugins)
    for plugin in plugins:
        _ACTIVE[plugin.source] += 1
        _forget_stale(plugin)
        for cond in plugin.conditions:
            try:
                CONDITIONS.register(cond, plugin.source)
            except ValueError as exc:
                raise PluginError(f"{plugin.source}: {exc}") from None
        for name, factory in plugin.policies.items():
            if name in POLICIES and POLICY_SOURCES.get(name) == plugin.source:
                # the same file again: its latest version wins (a hot reload), as for conditions
                POLICIES.unregister(name)
            elif name in POLICIES:
                raise PluginError(
                    f"{plugin.source}: policy {name!r} is already registered (by {POLICY_SOURCES.get(name)})"
                )
            try:
                POLICIES.register(name)(factory)
            except ValueError as exc:
                raise PluginError(f"{plugin.source}: {exc}") from None
            POLICY_SOURCES[name] = plugin.source
            POLICY_HELP[name] = summary(factory.__doc__)
    return plugins


def _forget_stale(plugin: Plugin) -> None:
    """Forget what an earlier version of ``plugin``'s file registered and this one no longer
    defines (a hot reload that dropped a policy or condition must not keep the old one)."""
    from .policies import POLICIES, POLICY_HELP, POLICY_SOURCES

    for name in [n for n, src in POLICY_SOURCES.items() if src == plugin.source and n not in plugin.policies]:
        POLICIES.unregister(name)
        POLICY_SOURCES.pop(name, None)
        POLICY_HELP.pop(name, None)
    kept = {c.name for c in plugin.conditions}
    for name in [n for n, src in CONDITIONS.sources.items() if src == plugin.source and n not in kept]:
        CONDITIONS.unregister(name)


def deactivate(plugins: Iterable[Plugin]) -> None:
    """Take back an ``activate`` of these plugins: what they registered is forgotten once no
    activation holds them (a ``Simulation`` does this when it closes)."""
    from .policies import POLICIES, POLICY_HELP, POLICY_SOURCES

    for plugin in plugins:
        if _ACTIVE[plugin.source] <= 0:
            continue
        _ACTIVE[plugin.source] -= 1
        if _ACTIVE[plugin.source]:
            continue
        for cond in plugin.conditions:
            if CONDITIONS.sources.get(cond.name) == plugin.source:
                CONDITIONS.unregister(cond.name)
        for name in plugin.policies:
            if POLICY_SOURCES.get(name) == plugin.source:
                POLICIES.unregister(name)
                POLICY_SOURCES.pop(name, None)
                POLICY_HELP.pop(name, None)


@contextlib.contextmanager
def isolated() -> Iterator[None]:
    """Registries as they were before, after the block (for tests and one-off runs)."""
    from .policies import POLICIES, POLICY_HELP, POLICY_SOURCES

    policies = {n: POLICIES.get(n) for n in POLICIES.names()}
    helps, sources = dict(POLICY_HELP), dict(POLICY_SOURCES)
    conditions = {c.name: (c, CONDITIONS.sources.get(c.name, "")) for c in CONDITIONS}
    active = Counter(_ACTIVE)
    try:
        yield
    finally:
        for name in POLICIES.names():
            POLICIES.unregister(name)
        for name, factory in policies.items():
            POLICIES.register(name)(factory)
        POLICY_HELP.clear()
        POLICY_HELP.update(helps)
        POLICY_SOURCES.clear()
        POLICY_SOURCES.update(sources)
        for cond in list(CONDITIONS):
            if cond.name not in conditions:
                CONDITIONS.unregister(cond.name)
        for cond, source in conditions.values():
            if cond.name not in CONDITIONS:
                CONDITIONS.register(cond, source)
        _ACTIVE.clear()
        _ACTIVE.update(active)
