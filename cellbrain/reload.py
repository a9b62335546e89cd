"""Hot reload: new flag, rule and plugin files swapped into a running cell between ticks.

``FileWatcher`` collects changes to the watched files in a background thread (watchfiles,
watching their folders, so editors that save by renaming a new file over the old one are
seen). ``HotReload.apply()``, called by the loop between two ticks, loads and validates the
new version of every file, builds it, and asks the target to swap it in
(``ReloadTarget.swap``), which keeps working memory, task memory and the machine's state.
Anything invalid (a YAML error, a rule naming an unknown colour, a plugin that does not
import, a machine that lacks the state the cell is in) is rejected with its one-line
``file:line:col`` message, the plugins' registrations are put back, and the cell goes on with
what it had.
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from ._experta import Rule
from .errors import CellbrainError, ConfigError
from .flags import FlagSet
from .logs import get_logger
from .plugins import Plugin, activate, deactivate, load_plugin, plugin_machine, plugin_rules
from .rules import RuleSet

log = get_logger("cellbrain.reload")


@dataclass(frozen=True)
class Definition:
    """What a cell is built from: its flags, rules and plugins, loaded and validated."""

    flags: FlagSet
    rules: RuleSet | None
    plugins: tuple[Plugin, ...] = ()

    @property
    def extra_rules(self) -> dict[str, Rule]:
        """The plugins' rules (``cellbrain.plugins.plugin_rules``)."""
        return plugin_rules(self.plugins)

    @property
    def machine(self) -> type | None:
        """The plugins' machine class, if one has one (``cellbrain.plugins.plugin_machine``)."""
        return plugin_machine(self.plugins)


class ReloadTarget(Protocol):
    """A running cell that can take a new definition; ``swap`` raises ``CellbrainError`` to
    refuse it (and must then leave the cell as it was)."""

    def swap(self, new: Definition) -> None:
        """Swap ``new`` in, keeping working memory, task memory and the machine's state."""


def one_line(exc: CellbrainError) -> str:
    """The first problem of an error, with how many more there are."""
    if isinstance(exc, ConfigError):
        more = len(exc.problems) - 1
        return str(exc.problems[0]) + (f" (and {more} more)" if more else "")
    return str(exc).splitlines()[0] if str(exc) else type(exc).__name__


class FileWatcher:
    """Which of ``paths`` changed since the last ``changed()``; ``start()`` begins watching."""

    def __init__(self, paths: Iterable[str | Path], *, debounce_ms: int = 50) -> None:
        self.paths = {str(Path(p).resolve()) for p in paths}
        self.debounce_ms = debounce_ms
        self._queue: queue.SimpleQueue[str] = queue.SimpleQueue()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.ready = threading.Event()  # set once the watch is in place

    def start(self) -> None:
        """Start the watching thread (a daemon: it never keeps the process alive)."""
        self._thread = threading.Thread(target=self._watch, name="cellbrain-watch", daemon=True)
        self._thread.start()

    def _watch(self) -> None:
        from watchfiles import watch

        folders = sorted({str(Path(p).parent) for p in self.paths})

        def wanted(change: Any, path: str) -> bool:
            return str(Path(path).resolve()) in self.paths

        self.ready.set()
        for changes in watch(
            *folders,
            watch_filter=wanted,
            debounce=self.debounce_ms,
            step=20,
            stop_event=self._stop,
            yield_on_timeout=False,
            raise_interrupt=False,
        ):
            for _, path in changes:
                self._queue.put(str(Path(path).resolve()))

    def changed(self) -> list[str]:
        """The watched files changed since the last call (sorted, each once)."""
        out: set[str] = set()
        while True:
            try:
                out.add(self._queue.get_nowait())
            except queue.Empty:
                return sorted(out)

    def notify(self, path: str | Path) -> None:
        """Report ``path`` as changed (what the thread does; also for tests and signals)."""
        self._queue.put(str(Path(path).resolve()))

    def close(self) -> None:
        """Stop watching."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)


@dataclass
class ReloadStats:
    """Reloads applied and rejected, and how long each took (ms)."""

    applied: int = 0
    rejected: int = 0
    ms: list[float] = field(default_factory=list)
    last_error: str | None = None

    def report(self) -> dict[str, Any]:
        """``{"applied", "rejected", "ms": {"median", "max"}, "last_error"}``."""
        ms = sorted(self.ms)
        return {
            "applied": self.applied,
            "rejected": self.rejected,
            "ms": {"median": round(ms[len(ms) // 2], 3), "max": round(ms[-1], 3)} if ms else None,
            **({"last_error": self.last_error} if self.last_error else {}),
        }


class HotReload:
    """Loads ``files`` again when they change and swaps the result into ``target``.

    ``load(plugins)`` builds a ``Definition`` from the files with ``plugins`` (already
    imported and activated) and raises ``CellbrainError`` (usually ``ConfigError``) on any
    problem. ``current`` is the running definition. Constructing it does no I/O.
    """

    def __init__(
        self,
        target: ReloadTarget,
        *,
        current: Definition,
        load: Callable[[Sequence[Plugin]], Definition],
        plugin_files: Sequence[str] = (),
        watcher: FileWatcher | None = None,
        on_result: Callable[[bool, str], None] | None = None,
    ) -> None:
        self.target = target
        self.current = current
        self.load = load
        self.plugin_files = tuple(plugin_files)
        self.watcher = watcher
        self.on_result = on_result
        self.stats = ReloadStats()

    def pending(self) -> list[str]:
        """The files changed since the last check (empty without a watcher)."""
        return self.watcher.changed() if self.watcher is not None else []

    def apply(self, changed: Sequence[str] = ("",)) -> bool | None:
        """Reload now (``changed``: what changed, for the log). True: applied, False: rejected,
        None: nothing to do."""
        if not changed:
            return None
        start = time.perf_counter()
        old = self.current
        plugins: list[Plugin] = []
        swapped = False
        new = old
        message = ""
        try:
            plugins = [load_plugin(p) for p in self.plugin_files]
            if plugins:
                deactivate(old.plugins)
                activate(plugins)
            new = self.load(plugins)
            self.target.swap(new)
            swapped = True
        except CellbrainError as exc:
            message = one_line(exc)
        except Exception as exc:  # the new files' code failed as no check foresaw: not applied
            message = f"{type(exc).__name__}: {exc}".splitlines()[0]
            log.error("reload failed", error=message)
        finally:
            if plugins and not swapped:  # put the registrations back as they were
                deactivate(plugins)
                activate(old.plugins)
        ms = (time.perf_counter() - start) * 1000.0
        self.stats.ms.append(ms)
        files = [Path(c).name for c in changed if c]
        if swapped:
            self.current = new
            self.stats.applied += 1
            message = f"applied: {', '.join(files) or 'the files'} in {ms:.1f} ms"
            log.info("reload applied", files=files, ms=round(ms, 3))
        else:
            self.stats.rejected += 1
            self.stats.last_error = message
            log.info("reload rejected", files=files, error=message)
        if self.on_result is not None:
            self.on_result(swapped, message)
        return swapped


def check_inventory(old: FlagSet, new: FlagSet) -> None:
    """Refuse new flags with another inventory: the blocks on the table, the stock slots and the
    machine's ledger are the running cell's (``CellRuntimeError``)."""
    from .errors import CellRuntimeError

    if dict(new.inventory) != dict(old.inventory):
        raise CellRuntimeError(
            f"{new.source}: the inventory changed ({_inventory(old)} -> {_inventory(new)}); the "
            "blocks on the table cannot change while the cell runs: restart it"
        )


def _inventory(flags: FlagSet) -> str:
    return ", ".join(f"{c} {n}" for c, n in flags.inventory.items())


def swap_into(
    cell: Any, new: Definition, *, old_flags: FlagSet, policy_name: str, build_policy: Callable[[], Any]
) -> None:
    """Swap ``new`` into a running ``Cell``: the policy ``build_policy()`` makes (policy
    ``policy_name``) and the plugins' rules and machine class, keeping its working memory, task
    memory and machine state. On any failure (another inventory than ``old_flags``', a policy
    that cannot be built, a machine without the current state, rules that do not build) the
    cell is left as it was (``CellbrainError``)."""
    from .errors import CellRuntimeError
    from .statemachine import StateMachine

    check_inventory(old_flags, new.flags)
    try:
        policy = build_policy()
    except CellbrainError:
        raise
    except (TypeError, ValueError) as exc:  # a policy factory's complaint about its arguments
        raise CellRuntimeError(f"policy {policy_name!r} cannot be built: {exc}") from None
    except Exception as exc:  # a plugin's factory failing otherwise: its code, not the cell's
        raise CellRuntimeError(
            f"policy {policy_name!r} cannot be built: {type(exc).__name__}: {exc}"
        ) from None
    extra_rules = new.extra_rules
    machine_class: type[StateMachine] = new.machine or StateMachine
    new_machine = None
    if type(cell.machine) is not machine_class:
        try:
            new_machine = machine_class.adopt(cell.machine)  # refuses a state the class lacks
        except CellbrainError:
            raise
        except Exception as exc:  # the plugin's machine failed to start
            raise CellRuntimeError(
                f"machine {machine_class.__name__} cannot take over: {type(exc).__name__}: {exc}"
            ) from None
    engine = cell.engine
    old_policy, old_rules = engine.policy, engine.extra_rules
    try:
        engine.extra_rules = dict(extra_rules)
        engine.reload(policy)
    except Exception as exc:
        engine.extra_rules = old_rules
        engine.reload(old_policy)
        raise CellRuntimeError(f"the new rules do not build: {type(exc).__name__}: {exc}") from None
    if new_machine is not None:
        cell.machine = new_machine


__all__ = [
    "Definition",
    "FileWatcher",
    "HotReload",
    "ReloadStats",
    "ReloadTarget",
    "check_inventory",
    "one_line",
    "swap_into",
]
