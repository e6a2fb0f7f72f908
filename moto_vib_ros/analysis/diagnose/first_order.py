"""First-order (Born) regressions of the residual on a dictionary's responses: how element laws and
structural changes are screened (:mod:`.kinds`) before the best are refined by
:func:`.refinement.refine_effect`."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from moto_vib_ros.analysis.diagnose.comparisons import Comparison
from moto_vib_ros.analysis.diagnose.context import Context
from moto_vib_ros.analysis.diagnose.residuals import span_len

__all__ = ["FirstOrder"]


class FirstOrder:
    """First-order (Born) regressions of the current residual on a dictionary's responses, over the fit span.

    ``of(basis)(names)`` -> ``(coefficients, predicted fit cost)``: the current model's cost over all
    comparisons, less the reduction the regression achieves on the basis's comparisons (so fits screened on
    different paths rank together). Each comparison's band-passed measurement and residual are made once.
    """

    def __init__(self, ctx: Context) -> None:
        self.ctx = ctx
        self.span = ctx.split.fit
        self.total = ctx.fit_cost
        self._weighted: dict[Comparison, tuple[np.ndarray, float]] = {}
        self._of: dict[int, Callable[[Sequence[str]], tuple[np.ndarray, float]]] = {}  # by id of a live basis

    def _residual(self, key: Comparison) -> tuple[np.ndarray, float]:
        """(weighted band-passed residual, weight 1 / rms of the measurement) of comparison ``key``."""
        if key not in self._weighted:
            ctx, span = self.ctx, self.span
            m_bp = ctx.scorer.bp(ctx.meas[key.output])[span]
            w = 1.0 / math.sqrt(np.mean(m_bp**2))
            self._weighted[key] = ((m_bp - ctx.scorer.bp(ctx.pred[key])[span]) * w, w)
        return self._weighted[key]

    def of(self, basis: dict[str, dict[Comparison, np.ndarray]]) -> Callable[[Sequence[str]], tuple[np.ndarray, float]]:
        """The regression on ``basis`` (made once per basis: every kind screening an element shares it)."""
        if id(basis) not in self._of:
            self._of[id(basis)] = self._regression(basis)
        return self._of[id(basis)]

    def _regression(self, basis: dict[str, dict[Comparison, np.ndarray]]
                    ) -> Callable[[Sequence[str]], tuple[np.ndarray, float]]:
        keys = list(next(iter(basis.values())))
        b = np.concatenate([self._residual(k)[0] for k in keys])
        n = span_len(self.span)
        path_cost = float(np.sum(b**2) / n)
        cols: dict[str, np.ndarray] = {}

        def column(bn: str) -> np.ndarray:  # weighted like the residual, made when first asked for
            if bn not in cols:
                cols[bn] = np.concatenate([basis[bn][k][self.span] * self._residual(k)[1] for k in keys])
            return cols[bn]

        def lsq(names: Sequence[str]) -> tuple[np.ndarray, float]:
            A = np.column_stack([column(bn) for bn in names])
            coef, *_ = np.linalg.lstsq(A, b, rcond=None)
            return coef, self.total - path_cost + float(np.sum((b - A @ coef) ** 2) / n)

        return lsq

    def one_column(self, keys: Sequence[Comparison]) -> Callable[[Sequence[np.ndarray]], tuple[float, float]]:
        """``fit(responses)`` -> ``(coefficient, predicted fit cost)`` of a single regressor, its full-length
        response per comparison of ``keys``: :meth:`of`'s regression by two dot products, for screening many
        candidate columns against one residual."""
        parts = [self._residual(k) for k in keys]
        b = np.concatenate([r for r, _ in parts])
        bb = float(b @ b)
        n = span_len(self.span)

        def fit(responses: Sequence[np.ndarray]) -> tuple[float, float]:
            col = np.concatenate([y[self.span] * w for y, (_, w) in zip(responses, parts, strict=True)])
            cc, cb = float(col @ col), float(col @ b)
            if cc <= 0.0:
                return 0.0, self.total
            return cb / cc, self.total - bb / n + (bb - cb * cb / cc) / n

        return fit
