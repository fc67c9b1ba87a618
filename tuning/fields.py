"""Which :class:`jaxtrack.VehicleParams` fields an optimiser may vary, chosen by name.

The one field-selection mechanism of tuning (:mod:`tuning.optimize`) and identification
(:mod:`tuning.identify`). The tunable fields, their units and their default bounds come from
:data:`jaxtrack.FIELDS` (``Field.tunable``, ``Field.bounds``): a new tunable parameter is one
entry there and no edit here. The numerical fields (``contact_width``, ``stop_width``) and
``g`` are refused by name.

:class:`FieldMap` maps an unconstrained vector ``z`` with one entry per tunable field, in the
order of :func:`tunable_fields`, to the field values: ``x = lo + (hi - lo) sigmoid(z)``
(``transform="sigmoid"``: inside the bounds) or ``x = exp(z)`` (``"log"``: positive, no
bounds). The fields that are not varied keep the base vehicle's value through a mask, so the
map has the same shape and pytree structure for every choice of fields: one compiled function
serves them all.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

import jaxtrack as jt
from jaxtrack.numerics.rollout import READING_FIELDS

TRANSFORMS = ("sigmoid", "log")


def tunable_fields() -> tuple[str, ...]:
    """The physical :class:`jaxtrack.VehicleParams` fields, in the order of ``FIELDS``."""
    return tuple(n for n, f in jt.FIELDS.items() if f.tunable)


def check_fields(names: str | Iterable[str], *, extra: tuple[str, ...] = (),
                 what: str = "vary") -> tuple[str, ...]:
    """``names`` (a sequence, or ``"K_g,m_e"``) as a tuple, each a tunable field or in ``extra``.

    An unknown name or a numerical field is a ``ValueError`` naming it and listing the allowed
    names; so is an empty selection or a repeated name.
    """
    if isinstance(names, str):
        names = [n.strip() for n in names.split(",") if n.strip()]
    names = tuple(names)
    allowed = extra + tunable_fields()
    for n in names:
        if n in allowed:
            continue
        if n in jt.FIELDS:
            f = jt.FIELDS[n]
            reason = (f"{n!r} ({f.description}, {f.unit}) is not a design parameter (a "
                      "numerical setting of the model, or a constant) and is never varied")
        else:
            reason = f"{n!r} is not a VehicleParams field"
        raise ValueError(f"{what}: {reason}; choose from {', '.join(allowed)}")
    if not names:
        raise ValueError(f"{what}: choose at least one of {', '.join(allowed)}")
    if len(set(names)) != len(names):
        raise ValueError(f"{what} = {names}: a name is repeated")
    return names


def default_bounds(name: str) -> tuple[float, float]:
    """The default interval of a tunable field, in its unit (``jaxtrack.FIELDS``)."""
    lo, hi = jt.FIELDS[check_fields((name,), what="bounds")[0]].bounds
    return float(lo), float(hi)


class FieldMap(eqx.Module):
    """``z`` (n_tunable,) -> the values of every tunable field (the unvaried ones: the base's).

    Attributes:
        lower, upper: bounds of every tunable field, in its unit (``"sigmoid"``).
        base: the base vehicle's values.
        mask: 1.0 where the field is varied.
        transform: ``"sigmoid"`` or ``"log"`` (static).
        moves_readings: whether a varied field moves the stations at which the model reads
            the track (``jaxtrack.model.dynamics.READING_FIELDS``; static). When not, the
            track table of a rollout is the same for every ``z`` and is made outside the
            differentiated function (tuning.optimize.value_and_grad).
    """

    lower: Any
    upper: Any
    base: Any
    mask: Any
    transform: str = eqx.field(static=True, default="sigmoid")
    moves_readings: bool = eqx.field(static=True, default=True)

    @classmethod
    def create(cls, vehicle, vary, *, bounds: dict | None = None,
               transform: str = "sigmoid") -> FieldMap:
        """The map for the fields ``vary`` (names; others in it, e.g. ``"K"``, are ignored)
        around ``vehicle``, with ``bounds = {"K_g": (lo, hi), ...}`` overriding the defaults."""
        if transform not in TRANSFORMS:
            raise ValueError(f"transform must be one of {TRANSFORMS}, got {transform!r}")
        names = tunable_fields()
        b = {n: tuple(float(x) for x in jt.FIELDS[n].bounds) for n in names}
        for n, lohi in (bounds or {}).items():
            check_fields((n,), what="bounds")
            try:
                lo, hi = (float(x) for x in lohi)
            except (TypeError, ValueError):
                raise ValueError(f"bounds of {n}: give (lower, upper) in {jt.FIELDS[n].unit}, "
                                 f"got {lohi!r}") from None
            b[n] = (lo, hi)
        base = np.array([float(getattr(vehicle, n)) for n in names])
        for i, n in enumerate(names):
            lo, hi = b[n]
            unit = jt.FIELDS[n].unit
            if not 0 < lo < hi < math.inf:
                raise ValueError(f"bounds of {n} = ({lo}, {hi}) {unit}: need "
                                 "0 < lower < upper < inf")
            if transform == "sigmoid" and n in vary and not lo < base[i] < hi:
                raise ValueError(f"the starting {n} = {base[i]} {unit} is outside its bounds "
                                 f"({lo}, {hi}) {unit}")
        f = lambda x: jnp.asarray(x, dtype=float)
        return cls(f([b[n][0] for n in names]), f([b[n][1] for n in names]), f(base),
                   f([1.0 if n in vary else 0.0 for n in names]), transform,
                   any(n in vary for n in READING_FIELDS))

    def values(self, z):
        """The values [each field's unit] of every tunable field at ``z``."""
        if self.transform == "log":
            x = jnp.exp(z)
        else:
            x = self.lower + (self.upper - self.lower) * jax.nn.sigmoid(z)
        return jnp.where(self.mask > 0, x, self.base)

    def encode(self, values):
        """The ``z`` of given values (clipped just inside the bounds for ``"sigmoid"``)."""
        values = jnp.asarray(values, dtype=float)
        if self.transform == "log":
            return jnp.log(values)
        frac = jnp.clip((values - self.lower) / (self.upper - self.lower), 1e-12, 1 - 1e-12)
        return jnp.log(frac) - jnp.log1p(-frac)

    def vehicle(self, z, base):
        """``base`` (:class:`jaxtrack.VehicleParams`) with the varied fields set from ``z``."""
        return with_values(base, self.values(z))

    @property
    def varied(self) -> tuple[str, ...]:
        """The names of the varied fields (concrete maps only)."""
        return tuple(n for n, m in zip(tunable_fields(), np.asarray(self.mask), strict=True)
                     if m > 0)


def with_values(vehicle, values):
    """``vehicle`` with every tunable field set from ``values`` (order of tunable_fields)."""
    return vehicle.replace(**dict(zip(tunable_fields(), values, strict=True)))


def values_of(vehicle) -> np.ndarray:
    """The tunable fields of ``vehicle`` as a vector (order of :func:`tunable_fields`)."""
    return np.array([float(getattr(vehicle, n)) for n in tunable_fields()])


__all__ = ["TRANSFORMS", "tunable_fields", "check_fields", "default_bounds", "FieldMap",
           "with_values", "values_of"]
