"""The parameter service: get, set and describe every gain of the running laws.

The gains of each law are its validated, immutable pydantic model
(:attr:`gyrover.control.base.Controller.gains`). A ``set`` builds a new model from the
current values and the given ones (pydantic validates every field and the model's own
constraints); nothing changes unless all of it is valid. The controller applies an
accepted set at the next period boundary and logs it as an event.
"""

from __future__ import annotations

import math

from pydantic import BaseModel, ValidationError

from .._hints import did_you_mean

__all__ = ["ParamsError", "ParamStore"]


class ParamsError(ValueError):
    """A parameter change that is not acceptable (one line)."""


def _message(e: ValidationError) -> str:
    err = e.errors()[0]
    loc = ".".join(str(p) for p in err.get("loc", ())) or "value"
    return f"{loc}: {err.get('msg', str(e)).removeprefix('Value error, ')}"


class ParamStore:
    """The current gains of every law the controller has run, by law key ``task/name``."""

    def __init__(self) -> None:
        self._gains: dict[str, BaseModel] = {}
        self._preset: dict[str, dict] = {}

    def gains(self, key: str, model: type[BaseModel], initial: BaseModel | None = None
              ) -> BaseModel:
        if key not in self._gains:
            g = initial if initial is not None else model()
            if key in self._preset:  # a restarted controller's gains for this law
                try:
                    g = type(g)(**{**g.model_dump(), **self._preset.pop(key)})
                except ValidationError:
                    pass
            self._gains[key] = g
        return self._gains[key]

    def preset(self, key: str, values: dict) -> None:
        """Gains for a law not built yet, applied when :meth:`gains` first builds it."""
        self._preset[key] = dict(values)

    def all_values(self) -> dict[str, dict[str, float]]:
        """Every law's gains: of the laws built, and those preset for laws not built yet."""
        return {**{k: dict(v) for k, v in self._preset.items()},
                **{k: self.get(k) for k in self._gains}}

    def has(self, key: str) -> bool:
        return key in self._gains

    def get(self, key: str) -> dict[str, float]:
        return {k: float(v) for k, v in self._gains[key].model_dump().items()}

    def describe(self, key: str) -> dict[str, dict]:
        g = self._gains[key]
        schema = type(g).model_json_schema()["properties"]
        out = {}
        for name, prop in schema.items():
            out[name] = {k: prop[k] for k in ("description", "default", "minimum", "maximum",
                                              "exclusiveMinimum", "exclusiveMaximum")
                         if k in prop}
            out[name]["value"] = float(getattr(g, name))
        return out

    def validate(self, key: str, values: dict) -> BaseModel:
        """The gains with ``values`` applied; raises :class:`ParamsError`, changes nothing."""
        g = self._gains[key]
        fields = type(g).model_fields
        for name, v in values.items():
            if name not in fields:
                raise ParamsError(f"unknown parameter {name!r}{did_you_mean(name, fields)} "
                                  f"(known: {', '.join(fields)})")
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise ParamsError(f"{name}: expected a finite number, got {v!r}")
        try:
            return type(g)(**{**g.model_dump(), **values})
        except ValidationError as e:
            raise ParamsError(_message(e)) from None

    def commit(self, key: str, gains: BaseModel) -> None:
        self._gains[key] = gains
