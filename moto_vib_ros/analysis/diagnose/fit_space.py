"""An effect as a fitter varies it: its fitted parameters as a vector within their bounds, scaled to order 1
(log where the kind says so), and the effect rebuilt from that vector. The scaling is each kind's
(:class:`~.kinds.base.Hint`); the bounds and null values are the effect's physics."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace

import numpy as np

from moto_vib_ros.analysis.diagnose.kinds import kind_of
from moto_vib_ros.model.effects import Effect

__all__ = ["bounds", "derived_intervals", "fitted_form", "fitted_parameters", "reduced", "to_fit_space", "vector",
           "with_fitted", "with_vector"]


def fitted_parameters(effect: Effect) -> tuple[str, ...]:
    """The parameters a fitter varies: the effect's free ones that are set (:meth:`Effect.free_parameters`)."""
    return effect.free_parameters()


def vector(effect: Effect) -> np.ndarray:
    """The fitted parameters' values (the start of a fit)."""
    return np.array([float(getattr(effect, k)) for k in fitted_parameters(effect)])


def bounds(effect: Effect) -> tuple[np.ndarray, np.ndarray]:
    ps = [effect.PARAMETERS[k] for k in fitted_parameters(effect)]
    return np.array([p.low for p in ps]), np.array([p.high for p in ps])


def with_vector(effect: Effect, x: Sequence[float] | np.ndarray) -> Effect:
    """A copy with the fitted parameters set to ``x``, clipped into their bounds."""
    lo, hi = bounds(effect)
    xs = np.clip(np.asarray(x, float), lo, hi)
    return replace(effect, **{k: float(v) for k, v in zip(fitted_parameters(effect), xs, strict=True)})


def to_fit_space(effect: Effect, t_ref: float = 0.0) -> tuple[np.ndarray, Callable[[np.ndarray], Effect]]:
    """``(z0, build)``: scaled (log where hinted) variables of order 1 and their effect; ``t_ref`` [s] is the
    stamp time a fit starts at (a kind with a phase in stamp time refers it there)."""
    kind = kind_of(effect)
    if kind.fit_space is not None:
        return kind.fit_space(effect, t_ref)
    names = fitted_parameters(effect)
    hints = [kind.hint(k) for k in names]
    x0 = vector(effect)
    scale = np.array([1.0 if h.log else max(abs(v), h.scale) for h, v in zip(hints, x0, strict=True)])
    logs = np.array([h.log for h in hints])
    z0 = np.where(logs, np.log(np.maximum(x0, 1e-300)), x0 / scale)

    def build(z: np.ndarray) -> Effect:
        z = np.asarray(z, float)  # a search may step far out in log space: exp past 700 overflows
        return with_vector(effect, np.where(logs, np.exp(np.clip(z, -700.0, 700.0)), z * scale))

    return z0, build


def reduced(effect: Effect, keep: Sequence[str]) -> Effect:
    """The same effect with only the parameters in ``keep`` (an effect with :attr:`Effect.OPTIONAL_PARTS`)."""
    return kind_of(effect).reduced(effect, keep)


def fitted_form(effect: Effect) -> Effect:
    """The effect as a fitter varies it (parameters derived from fitted ones left out)."""
    return kind_of(effect).fitted_form(effect)


def with_fitted(effect: Effect, fitted: Effect, speed_m_s: float | None) -> Effect:
    """``effect`` with the fitted values of ``fitted`` (a :func:`fitted_form`), derived ones re-derived."""
    return kind_of(effect).with_fitted(effect, fitted, speed_m_s)


def derived_intervals(effect: Effect, intervals: Mapping[str, Sequence[float]], speed_m_s: float | None
                      ) -> dict[str, list[float]]:
    """Intervals of the derived parameters, from those of the fitted ones."""
    return kind_of(effect).derived_intervals(effect, intervals, speed_m_s)
