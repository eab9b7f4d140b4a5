"""The run configuration every on-board program reads (``<run>/config.json``)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from .messages import MODES

__all__ = ["RunConfig", "load_config", "MODE_TASK", "scenario_of"]

#: the task (and its scenario defaults) behind each mode
MODE_TASK = {"balance": "balance", "position": "position", "line": "line", "route": "route",
             "manual": "balance", "idle": "balance", "safe_stop": "balance"}


class RunConfig(BaseModel):
    """What ``gyrover robot`` was asked to do; validated once, read by every program."""

    model_config = ConfigDict(frozen=True, extra="forbid")
    mode: str = "balance"
    controller: str = "improved"
    goal: tuple[float, float] | None = None
    line: tuple[float, float, float, float] | None = None
    waypoints: tuple[tuple[float, float], ...] | None = None
    sets: dict[str, str | float | int] = Field(default_factory=dict)  #: scenario keys
    clock: Literal["sim", "real"] = "sim"
    engine: Literal["numpy", "numba"] = "numpy"
    #: the robot behind the sensor server: "inproc" (simulated) or "python:MODULE:CLASS"
    hardware: str = Field("inproc", pattern=r"^(inproc|python:[\w.]+:\w+)$")
    duration: float = Field(20.0, gt=0, allow_inf_nan=False)
    run_dir: str
    sock_dir: str
    log: str | None = None
    host: str = "127.0.0.1"
    port: int = Field(0, ge=0, le=65535)
    token: str = ""
    watchdog_periods: int = Field(20, ge=1)  #: sensor server: command age before the safety law
    link_timeout: float = Field(0.5, gt=0)  #: operator link watchdog [s]
    truth_every: int = Field(1, ge=1)  #: publish the true state every N periods
    allow_faults: bool = False  #: accept fault injections (tests)
    rt: bool = False  #: SCHED_FIFO, mlockall for the real-time pair where permitted
    circle: float | None = Field(None, gt=0, allow_inf_nan=False)  #: balance circles [m]
    programs: tuple[str, ...] = ("sensor", "controller", "camera", "comm", "recorder")
    rate_limit: float = Field(50.0, gt=0)  #: supervising commands per second per client

    @model_validator(mode="after")
    def _recorder_needs_a_log(self):
        if self.log is None and "recorder" in self.programs:
            object.__setattr__(self, "programs",
                               tuple(p for p in self.programs if p != "recorder"))
        return self

    @field_validator("mode")
    @classmethod
    def _mode(cls, v: str) -> str:
        if v not in MODES:
            raise ValueError(f"unknown mode {v!r} (choose from {', '.join(MODES)})")
        return v

    @field_validator("goal", "line", "waypoints")
    @classmethod
    def _finite(cls, v):
        if v is None:
            return v
        flat = [x for p in v for x in (p if isinstance(p, tuple | list) else (p,))]
        if not all(math.isfinite(x) for x in flat):
            raise ValueError("coordinates must be finite")
        return v


def load_config(path: str | Path) -> RunConfig:
    return RunConfig.model_validate(json.loads(Path(path).read_text()))


def scenario_overrides(cfg: RunConfig) -> dict:
    """Scenario keys of the run: the given keys, the duration, the task keys of the mode."""
    o: dict = dict(cfg.sets)
    o["duration"] = cfg.duration
    if cfg.mode == "position" and cfg.goal is not None:
        o["goal_x"], o["goal_y"] = cfg.goal
    if cfg.mode == "route" and cfg.waypoints is not None:
        o["waypoints"] = " ".join(f"{x!r},{y!r}" for x, y in cfg.waypoints)
    return o


def scenario_of(cfg: RunConfig):
    """The resolved :class:`gyrover.scenario.Scenario` of the run's starting mode."""
    from ..scenario import load_scenario

    task = MODE_TASK[cfg.mode]
    name = cfg.controller if cfg.mode in ("balance", "position", "line", "route") \
        else "improved"
    sc = load_scenario(task, name, overrides=scenario_overrides(cfg))
    if cfg.mode == "line" and cfg.line is not None:
        import dataclasses

        import numpy as np

        x1, y1, x2, y2 = cfg.line
        if x1 == x2 and y1 == y2:
            from ..scenario import ScenarioError

            raise ScenarioError("line: P1 and P2 must differ")
        sc = dataclasses.replace(sc, ref=np.array([x1, y1, x2, y2], dtype=float))
    return sc
