"""Plugin discovery and isolation, on pluggy.

Plugins are found through the entry-point groups ``groundling.<kind>`` (kinds:
parsers, perception, actuators, dialogue), exactly as pytest finds its plugins.
The manager never imports a plugin by name and never lets one plugin take the
runtime down: a plugin that fails to import, declares a hook the runtime does
not know, or whose ``groundling_behaviours`` or ``groundling_beliefs`` raises
(or answers with something else than behaviour or belief classes) is recorded as *failed* with
its reason and left out; a hook that raises later is logged with the plugin's
name and skipped for that call, and the plugin is listed *degraded* from then on
with the hook and the reason, so ``groundling plugins`` never calls a plugin
"ok" that has already failed a call. A degraded plugin's behaviours stay usable:
one hook's fault (a speaker unplugged) need not take the rest away.

Plugins can be switched off by name, before they are imported, with
``GROUNDLING_DISABLE_PLUGINS=a,b`` or the command line's ``-p no:NAME``.
"""

from __future__ import annotations

import dataclasses
import importlib.metadata
import logging
import os
import re
import typing
from collections.abc import Iterable, Mapping

import pluggy
import py_trees

from groundling import hookspecs
from groundling.beliefs import base as belief_base

log = logging.getLogger("groundling.plugin_manager")

KINDS: tuple[str, ...] = ("parsers", "perception", "actuators", "dialogue")
ENTRY_POINT_GROUPS: dict[str, str] = {f"groundling.{kind}": kind for kind in KINDS}
DISABLE_ENV = "GROUNDLING_DISABLE_PLUGINS"

_BEHAVIOUR_KEY = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")

Status = typing.Literal["ok", "degraded", "failed", "disabled"]
USABLE: frozenset[str] = frozenset({"ok", "degraded"})


@dataclasses.dataclass
class PluginRecord:
    """What the runtime knows about one plugin, whether it loaded or not."""

    name: str
    kind: str
    target: str  # the entry point's value, e.g. "groundling.plugins.dialogue.console"
    distribution: str | None = None
    version: str | None = None
    status: Status = "ok"
    reason: str = ""
    behaviours: dict[str, type[py_trees.behaviour.Behaviour]] = dataclasses.field(default_factory=dict)
    beliefs: dict[str, type[belief_base.Belief]] = dataclasses.field(default_factory=dict)  # KIND -> class, from groundling_beliefs
    hook_errors: dict[str, str] = dataclasses.field(default_factory=dict)  # hook name -> last call-time failure

    def as_dict(self) -> dict[str, typing.Any]:
        """A JSON-ready summary (behaviour classes by their keys, belief classes by their kinds)."""
        return {
            "kind": self.kind,
            "name": self.name,
            "target": self.target,
            "distribution": self.distribution,
            "version": self.version,
            "status": self.status,
            "reason": self.reason,
            "behaviours": sorted(self.behaviours),
            "beliefs": sorted(self.beliefs),
            "hook_errors": dict(self.hook_errors),
        }

    def hook_failed(self, hook_name: str, reason: str) -> None:
        """A hook raised when called: the plugin is degraded, with the latest reason per hook."""
        self.hook_errors[hook_name] = reason
        if self.status in USABLE:
            self.status = "degraded"
            self.reason = "; ".join(f"{hook} raised {why}" for hook, why in self.hook_errors.items())


def disabled_from_env(environ: Mapping[str, str] | None = None) -> set[str]:
    """Plugin names listed in ``GROUNDLING_DISABLE_PLUGINS`` (comma separated)."""
    value = (os.environ if environ is None else environ).get(DISABLE_ENV, "")
    return {name.strip() for name in value.split(",") if name.strip()}


def _reason(exc: BaseException) -> str:
    """``Type: message`` on one line, however many lines the message had."""
    text = " ".join(line.strip() for line in str(exc).strip().splitlines() if line.strip())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


class PluginManager:
    """Discovers plugins, keeps a record of each, and calls their hooks one at a time."""

    def __init__(self, disabled: Iterable[str] = ()) -> None:
        self.disabled: set[str] = set(disabled)
        self.records: dict[str, PluginRecord] = {}
        self._pm = pluggy.PluginManager(hookspecs.PROJECT)
        self._pm.add_hookspecs(hookspecs)

    # -- discovery ---------------------------------------------------------

    def discover(self, entry_points: Iterable[importlib.metadata.EntryPoint] | None = None) -> PluginManager:
        """Load every plugin announced in the groundling entry-point groups."""
        if entry_points is None:
            entry_points = [ep for group in ENTRY_POINT_GROUPS for ep in importlib.metadata.entry_points(group=group)]
        for ep in sorted(entry_points, key=lambda e: (KINDS.index(ENTRY_POINT_GROUPS[e.group]), e.name)):
            dist = getattr(ep, "dist", None)
            record = PluginRecord(
                name=ep.name,
                kind=ENTRY_POINT_GROUPS[ep.group],
                target=ep.value,
                distribution=dist.metadata["Name"] if dist is not None else None,
                version=dist.version if dist is not None else None,
            )
            self._admit(record, ep.load)
        return self

    def register(self, name: str, plugin: object, kind: str = "local") -> PluginRecord:
        """Register an in-process plugin object (embedding, notebooks, tests)."""
        record = PluginRecord(name=name, kind=kind, target=repr(plugin))
        self._admit(record, lambda: plugin)
        return record

    def _admit(self, record: PluginRecord, load: typing.Callable[[], object]) -> None:
        if record.name in self.records:
            other = self.records[record.name]
            record.status, record.reason = "failed", (f"name already taken by the {other.kind} plugin from {other.distribution or other.target}")
            log.warning("plugin %r skipped: %s", record.name, record.reason)
            self.records[f"{record.name} ({record.target})"] = record
            return
        self.records[record.name] = record
        if record.name in self.disabled:
            record.status, record.reason = "disabled", "disabled by request"
            return
        try:
            plugin = load()
        except (Exception, SystemExit) as exc:  # a broken plugin must not stop the runtime
            self._fail(record, f"import failed: {_reason(exc)}")
            return
        try:
            self._pm.register(plugin, name=record.name)
        except (Exception, pluggy.PluginValidationError) as exc:
            self._fail(record, f"invalid hooks: {_reason(exc)}")
            return
        unknown = [caller.name for caller in self._pm.get_hookcallers(plugin) or [] if caller.name.startswith("groundling_") and caller.spec is None]
        if unknown:
            self._pm.unregister(plugin)
            self._fail(record, f"implements unknown hook(s) {', '.join(sorted(unknown))}")
            return
        if self._collect_behaviours(record, plugin):
            self._collect_beliefs(record, plugin)

    def _collect_behaviours(self, record: PluginRecord, plugin: object) -> bool:
        impls = [i for i in self._pm.hook.groundling_behaviours.get_hookimpls() if i.plugin is plugin]
        for impl in impls:
            try:
                offered = impl.function()
            except Exception as exc:
                self._pm.unregister(plugin)
                self._fail(record, f"groundling_behaviours raised {_reason(exc)}")
                return False
            problem = _check_behaviours(offered)
            if problem:
                self._pm.unregister(plugin)
                self._fail(record, f"groundling_behaviours returned {problem}")
                return False
            if isinstance(offered, Mapping):  # None offers nothing; anything else was refused above
                record.behaviours.update(offered)
        return True

    def _collect_beliefs(self, record: PluginRecord, plugin: object) -> None:
        """Register the belief classes the plugin announces, so a logged belief decodes by kind; a bad answer fails the plugin."""
        for impl in [i for i in self._pm.hook.groundling_beliefs.get_hookimpls() if i.plugin is plugin]:
            try:
                announced = impl.function()
                found = _check_beliefs(announced)
            except Exception as exc:
                self._pm.unregister(plugin)
                self._fail(record, f"groundling_beliefs raised {_reason(exc)}")
                return
            if isinstance(found, str):
                self._pm.unregister(plugin)
                self._fail(record, f"groundling_beliefs returned {found}")
                return
            record.beliefs.update(found)

    def _fail(self, record: PluginRecord, reason: str) -> None:
        record.status, record.reason = "failed", reason
        log.warning("plugin %r (%s) skipped: %s", record.name, record.kind, reason)

    # -- queries -----------------------------------------------------------

    def behaviours(self) -> dict[str, type[py_trees.behaviour.Behaviour]]:
        """Every usable behaviour, keyed ``"<plugin>.<key>"`` as trees name them."""
        return {f"{record.name}.{key}": cls for record in self.records.values() if record.status in USABLE for key, cls in record.behaviours.items()}

    def beliefs(self) -> dict[str, type[belief_base.Belief]]:
        """Every belief class the usable plugins announce, keyed by its ``KIND``."""
        return {kind: cls for record in self.records.values() if record.status in USABLE for kind, cls in record.beliefs.items()}

    def unavailable(self) -> dict[str, str]:
        """Plugins that exist but cannot be used, with the reason, for error messages."""
        usable = {r.name for r in self.records.values() if r.status in USABLE}
        return {
            r.name: "disabled" if r.status == "disabled" else f"failed to load ({r.reason})"
            for r in self.records.values()
            if r.status not in USABLE and r.name not in usable
        }

    def implements(self, hook_name: str) -> bool:
        """True if at least one loaded plugin implements ``hook_name``."""
        return bool(getattr(self._pm.hook, hook_name).get_hookimpls())

    # -- calling hooks -------------------------------------------------------

    def call(self, hook_name: str, *, firstresult: bool = False, **kwargs: typing.Any) -> list[typing.Any]:
        """Call each implementation of a hook on its own, in pluggy's order.

        Unlike ``pm.hook.<name>(...)``, an implementation that raises is logged
        with its plugin's name and skipped, so one broken plugin costs only its
        own answer. ``None`` answers are dropped, as pluggy does; with
        ``firstresult`` the call stops at the first answer.
        """
        results: list[typing.Any] = []
        for impl in reversed(getattr(self._pm.hook, hook_name).get_hookimpls()):
            try:
                result = impl.function(**{arg: kwargs[arg] for arg in impl.argnames})
            except Exception as exc:
                log.warning("plugin %r: %s raised %s; skipped", impl.plugin_name, hook_name, _reason(exc))
                record = self.records.get(impl.plugin_name)
                if record is not None:
                    record.hook_failed(hook_name, _reason(exc))
                continue
            if result is not None:
                results.append(result)
                if firstresult:
                    break
        return results

    def call_first(self, hook_name: str, **kwargs: typing.Any) -> typing.Any:
        """The first non-``None`` answer to a hook, or ``None``."""
        results = self.call(hook_name, firstresult=True, **kwargs)
        return results[0] if results else None


def _check_beliefs(announced: object) -> dict[str, type[belief_base.Belief]] | str:
    """The announced belief classes by kind, each registered for decoding; or why the answer is not valid."""
    if announced is None:
        return {}
    if not isinstance(announced, (list, tuple)):
        return f"{type(announced).__name__}, expected a list of Belief subclasses"
    found: dict[str, type[belief_base.Belief]] = {}
    for cls in announced:
        try:
            belief_base.register(cls)
        except TypeError as exc:  # not a Belief subclass with a KIND, or its kind is another class's
            return str(exc)
        found[cls.KIND] = cls
    return found


def _check_behaviours(offered: object) -> str:
    """Why ``offered`` is not a valid ``groundling_behaviours`` answer, or ''."""
    if offered is None:
        return ""
    if not isinstance(offered, Mapping):
        return f"{type(offered).__name__}, expected a dict of name -> Behaviour subclass"
    for key, cls in offered.items():
        if not isinstance(key, str) or not _BEHAVIOUR_KEY.match(key):
            return f"bad behaviour key {key!r} (expected an identifier such as 'pick')"
        if not (isinstance(cls, type) and issubclass(cls, py_trees.behaviour.Behaviour)):
            return f"{key!r} -> {cls!r}, expected a py_trees.behaviour.Behaviour subclass"
    return ""
