"""Suggestions for misspelt names in error messages ("did you mean 'beta0'?")."""

from __future__ import annotations

import difflib
from collections.abc import Iterable

__all__ = ["did_you_mean"]


def did_you_mean(name: str, known: Iterable[str], n: int = 3) -> str:
    """``" (did you mean 'beta0'?)"`` for the closest of ``known`` to ``name``, else ``""``.

    Close means difflib's ratio >= 0.6, or a known name that starts with ``name``
    (``beta`` -> ``beta0``, ``beta_dot0``); at most ``n`` suggestions, the closest first.
    """
    known = sorted(set(known))
    close = difflib.get_close_matches(name, known, n=n, cutoff=0.6)
    close += [k for k in known if k.startswith(name) and k not in close]
    close = close[:n]
    if not close:
        return ""
    return " (did you mean " + " or ".join(repr(k) for k in close) + "?)"
