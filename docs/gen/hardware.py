"""Generators of docs/hardware.md."""

from __future__ import annotations

#: The generators of this module, by function name.
GENERATED: tuple[str, ...] = ()
