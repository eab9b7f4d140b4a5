"""Physical parameters of the Gyrover rolling-disk model (paper Sec. 3).

The paper gives no numbers for its robot. The defaults are representative of the
third-generation Gyrover described in the authors' other publications (a wheel of
about 34 cm diameter and about 7 kg), with the thin-disk inertia that the paper's
model assumes (I_x = m R^2 / 4 about a diameter, I_z = 2 I_x about the spin axis).
They are round, plausible figures, not measurements.
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

__all__ = ["Params", "PHYS_NAMES", "P_M", "P_R", "P_IX", "P_IZ", "P_G"]

#: Order of the physical parameters in the flat vectors the kernels use.
PHYS_NAMES: tuple[str, ...] = ("m", "R", "Ix", "Iz", "g")
_P = {n: i for i, n in enumerate(PHYS_NAMES)}
#: Indices of m, R, I_x, I_z, g in the parameter vector ``p`` (``pc``, ``pp``) of the kernels.
P_M, P_R, P_IX, P_IZ, P_G = _P["m"], _P["R"], _P["Ix"], _P["Iz"], _P["g"]

_M_DEFAULT = 7.0
_R_DEFAULT = 0.17
_IX_DEFAULT = _M_DEFAULT * _R_DEFAULT**2 / 4.0


class Params(BaseModel):
    """Immutable, validated physical parameters (SI units).

    Parameters
    ----------
    m : float
        Total mass [kg].
    R : float
        Wheel radius [m].
    Ix : float
        Moment of inertia about a diameter through the centre [kg m^2] (the paper's I_x).
    Iz : float, optional
        Moment of inertia about the spin axis [kg m^2]. Defaults to ``2 * Ix``
        (thin disk, the paper's assumption); the model is exact for any value.
    g : float
        Gravitational acceleration [m/s^2].

    Raises
    ------
    ValueError
        If a value is not a finite positive number (pydantic's ``ValidationError``
        is a subclass of ``ValueError``).
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    m: float = Field(_M_DEFAULT, description="total mass [kg]")
    R: float = Field(_R_DEFAULT, description="wheel radius [m]")
    Ix: float = Field(_IX_DEFAULT, description="inertia about a diameter [kg m^2]")
    Iz: float | None = Field(None, description="inertia about the spin axis [kg m^2]; default 2*Ix")
    g: float = Field(9.81, description="gravity [m/s^2]")

    @field_validator("m", "R", "Ix", "Iz", "g", mode="before")
    @classmethod
    def _finite_positive(cls, v: object, info) -> object:  # noqa: ANN001
        if v is None and info.field_name == "Iz":
            return v
        if isinstance(v, bool) or not isinstance(v, int | float | np.floating | np.integer):
            raise ValueError(f"{info.field_name} must be a number, got {v!r}")
        x = float(v)
        if not math.isfinite(x) or x <= 0.0:
            raise ValueError(f"{info.field_name} must be finite and positive, got {x!r}")
        return x

    @model_validator(mode="after")
    def _default_iz(self) -> Params:
        if self.Iz is None:
            object.__setattr__(self, "Iz", 2.0 * self.Ix)
        # finite inputs can still overflow in the products the kernels form (m = 1e308
        # gives m g R = inf): such parameters are as bad as a non-finite one
        m, R, Ix, Iz, g = self.m, self.R, self.Ix, self.Iz, self.g
        mR2 = m * R * R
        derived = {"m g R": m * g * R, "m R^2": mR2, "M22 = Ix + m R^2": Ix + mR2,
                   "Iz + m R^2": Iz + mR2, "Ix (Iz + m R^2)": Ix * (Iz + mR2),
                   "1 / (Ix (Iz + m R^2))": 1.0 / (Ix * (Iz + mR2)),
                   "G_m": m * g * R / (Ix + mR2), "J_m": (Iz + mR2) / (Ix + mR2)}
        for name, v in derived.items():
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"parameters give a non-finite or zero {name} ({v!r}): "
                                 f"m={m!r}, R={R!r}, Ix={Ix!r}, Iz={Iz!r}, g={g!r}")
        return self

    def as_array(self) -> np.ndarray:
        """The parameters as a float vector in the order of :data:`PHYS_NAMES`."""
        return np.array([getattr(self, n) for n in PHYS_NAMES], dtype=float)

    def replace(self, **changes: float) -> Params:
        """A copy with some fields changed (validated again)."""
        data = self.model_dump()
        if "Ix" in changes and "Iz" not in changes and self.Iz == 2.0 * self.Ix:
            data["Iz"] = None  # keep the thin-disk default tied to Ix
        data.update(changes)
        return Params(**data)

    # Reduced coefficients of eq. (6), general I_z (the paper's are the case I_z = 2 I_x).
    @property
    def M22(self) -> float:
        """M_22 = I_x + m R^2."""
        return self.Ix + self.m * self.R**2

    @property
    def Gm(self) -> float:
        """G_m = m g R / M_22."""
        return self.m * self.g * self.R / self.M22

    @property
    def Im(self) -> float:
        """I_m = (I_z - I_x + m R^2) / M_22 (equals (I_x + m R^2)/M_22 when I_z = 2 I_x)."""
        return (self.Iz - self.Ix + self.m * self.R**2) / self.M22

    @property
    def Jm(self) -> float:
        """J_m = (I_z + m R^2) / M_22 (equals (2 I_x + m R^2)/M_22 when I_z = 2 I_x)."""
        return (self.Iz + self.m * self.R**2) / self.M22
