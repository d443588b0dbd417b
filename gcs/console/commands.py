"""The command palette (ctrl+p) lists the vehicle and fleet actions by name, with their keys: a
way to find and run them without remembering a ctrl+ combination. A command runs the same
action as its key, so it asks the same confirmation first."""

from __future__ import annotations

from functools import partial

from textual.command import DiscoveryHit, Hit, Hits, Provider

from .keymap import GROUPS, KEYS, Key, shown

__all__ = ["ActionCommands"]

_LISTED = GROUPS[:2]  # the selected vehicle's and the fleet's actions


def _listed() -> list[Key]:
    return [k for k in KEYS if k.group in _LISTED and k.scope == "screen"]


class ActionCommands(Provider):
    def _keys(self, k: Key) -> str:
        keymap = getattr(self.app, "keymap", {})
        return shown(keymap.get(k.id, k.keys))

    async def _run(self, k: Key) -> None:
        await self.screen.run_action(k.action)

    async def discover(self) -> Hits:
        for k in _listed():
            yield DiscoveryHit(k.help, partial(self._run, k), help=f"key: {self._keys(k)}")

    async def search(self, query: str) -> Hits:
        matcher = self.matcher(query)
        for k in _listed():
            score = matcher.match(k.help)
            if score > 0:
                yield Hit(score, matcher.highlight(k.help), partial(self._run, k), help=f"key: {self._keys(k)}")
