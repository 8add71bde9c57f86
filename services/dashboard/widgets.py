"""A dropdown whose options are keyed items with labels that change (progress, costs)."""

from __future__ import annotations

from collections.abc import Callable, Hashable, Sequence
from typing import Any

import viser

EMPTY = "–"


class Choice:
    """A dropdown over (key, label) items that calls `on_pick(key)` for the user's picks only.

    Setting the items or the current key from code never calls `on_pick` (viser calls update
    callbacks for assignments too; those events carry no client).
    """

    def __init__(self, gui: viser.GuiApi, label: str, on_pick: Callable[[Any], None],
                 **kwargs: Any):  # fmt: skip
        self.dropdown = gui.add_dropdown(label, (EMPTY,), **kwargs)
        self._keys: dict[str, Hashable] = {}
        self._labels: dict[Hashable, str] = {}
        self._on_pick = on_pick
        self.dropdown.on_update(self._picked)

    @property
    def key(self) -> Hashable | None:
        return self._keys.get(self.dropdown.value)

    def set_items(self, items: Sequence[tuple[Hashable, str]], key: Hashable | None) -> None:
        """Show `items`, `key` selected (the first item if `key` is not among them)."""
        self._keys = {label: k for k, label in items}
        self._labels = {k: label for k, label in items}
        options = [label for _, label in items] or [EMPTY]
        if tuple(options) != self.dropdown.options:
            self.dropdown.options = options
        self.dropdown.value = self._labels.get(key, options[0])

    def _picked(self, event: viser.GuiEvent) -> None:
        if event.client is None:
            return
        key = self._keys.get(self.dropdown.value)
        if key is not None:
            self._on_pick(key)
