"""Candidate sources: one per family of effects, each turning a :class:`~.stages.Proposal` into fitted
candidates (:class:`~.context.Fit`) through the family's kinds (:mod:`.kinds`). :data:`SOURCES` is the
registry, in the order they are asked. A family of directly fitted kinds asks each in turn; the element
laws and the structural changes are screened to first order and the best refined. A new kind in a family
is its effect module and its kind module; a new family is one source here.

Families: the ride's input stage (a wheelbase delay), the sensors (stamp offsets and clocks, gains,
low-pass filters), the rider's body (a mass scale), sources of excitation (engine harmonics at the
residual's narrowband peaks), element laws (screened to first order, the best integrated), and
structural changes (an element's k and c, an element the model lacks, a node's mass, a body on a mount).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from moto_vib_ros.analysis.diagnose.context import Context, Fit
from moto_vib_ros.analysis.diagnose.first_order import FirstOrder
from moto_vib_ros.analysis.diagnose.kinds import Kind, kinds_in
from moto_vib_ros.analysis.diagnose.refinement import fit_subspan, refine_effect
from moto_vib_ros.analysis.diagnose.settings import (
    ELEMENT_SCREEN_MARGIN,
    FIT_NFEV,
    FIT_SPAN_S,
    NONLINEAR_FIT_NFEV,
    NONLINEAR_FIT_SPAN_S,
    PROMISE,
    QUICK_FIT_NFEV,
    QUICK_FIT_SPAN_S,
    REFINE_CANDIDATES,
    STRUCTURAL_CANDIDATES,
)
from moto_vib_ros.analysis.diagnose.stages import Characterisation, Proposal
from moto_vib_ros.model.effects import Effect
from moto_vib_ros.model.realisation import linear_part

__all__ = ["SOURCES", "Source", "propose"]


@dataclass(frozen=True)
class Source:
    """One family's candidates."""

    family: str
    propose: Callable[[Proposal], list[Fit]]


def _fitted(family: str) -> Callable[[Proposal], list[Fit]]:
    """A family of directly fitted kinds: each kind's fits in turn."""
    def propose(p: Proposal) -> list[Fit]:
        return [f for kind in kinds_in(family) if kind.propose is not None for f in kind.propose(p)]

    return propose


def _screened(p: Proposal, kinds: list[Kind]) -> list[tuple[float, Effect, str]]:
    """First-order candidates of ``kinds`` from every dictionary entry they screen: ``(predicted fit cost,
    effect, path)``, best first (the cost over all comparisons, less the reduction the first-order fit
    achieves on the entry's path: comparable across entries and with integrated fits)."""
    ctx, char = p.ctx, p.characterisation
    regress, lin = FirstOrder(ctx), linear_part(ctx.model)
    out = []
    entries = list(char.elements) + (list(char.structural) if any(k.screens != "element" for k in kinds) else [])
    for entry in entries:
        for kind in kinds:
            if kind.screens == entry.kind and kind.screen is not None:
                out += [(c, e, entry.path) for c, e in kind.screen(ctx, lin, regress, entry)]
    out.sort(key=lambda x: x[0])
    return out


def _element_laws(p: Proposal) -> list[Fit]:
    """Element effects screened to first order; those that promise the gain selection asks for and could beat
    what is found already are ranked by a short integrated fit each (first order underrates a strong
    nonlinearity: it ranks, it does not measure), and the best is refined in full."""
    ctx = p.ctx
    p.progress("element effects")
    screened = _screened(p, kinds_in("element laws"))
    best_other = min((f.cost_fit for f in p.found), default=math.inf)
    seen: set[tuple[str, str]] = set()
    promising = []
    for screened_cost, eff, _ in screened:  # best first; an element screened on both paths counts once
        key = (eff.name, str(eff.target))
        if (key in seen or screened_cost > (1 - PROMISE) * ctx.fit_cost
                or screened_cost > ELEMENT_SCREEN_MARGIN * best_other):
            continue
        seen.add(key)
        promising.append(eff)
    quick = []
    quick_span = fit_subspan(ctx.split, ctx.data.fs, QUICK_FIT_SPAN_S)
    for eff in promising[:REFINE_CANDIDATES]:
        p.progress(f"screen {eff.label}")
        q = refine_effect(ctx, eff, QUICK_FIT_SPAN_S, max_nfev=QUICK_FIT_NFEV)
        quick.append((q, ctx.cost_of(ctx.model.with_effects(q), quick_span)))
    if not quick:
        return []
    eff = min(quick, key=lambda q: q[1])[0]
    p.progress(f"refine {eff.label}")
    eff = refine_effect(ctx, eff, NONLINEAR_FIT_SPAN_S, max_nfev=NONLINEAR_FIT_NFEV)
    return [Fit(eff, ctx.cost_of(ctx.model.with_effects(eff)))]


def _structural(p: Proposal) -> list[Fit]:
    """Structural changes ranked by their first-order fits (after the element screening, which compares its
    first-order costs with integrated ones only), the best few per path refined; then a body on a mount, the
    best per path beside those (its three parameters would crowd the ranking)."""
    ctx = p.ctx
    kinds = kinds_in("structure")
    p.progress("structural changes")
    fits = []
    seen: set[tuple[str, str]] = set()
    per_path: dict[str, int] = {}
    for _, first_order, path in _screened(p, [k for k in kinds if not k.ranked_apart]):
        key = (first_order.name, str(first_order.target))
        if key in seen or per_path.get(path, 0) == STRUCTURAL_CANDIDATES:
            continue
        seen.add(key)
        per_path[path] = per_path.get(path, 0) + 1
        p.progress(f"refine {first_order.label}")
        eff = refine_effect(ctx, first_order, FIT_SPAN_S, max_nfev=FIT_NFEV)
        fits.append(Fit(eff, ctx.cost_of(ctx.model.with_effects(eff))))
    best: dict[str, tuple[float, Effect]] = {}
    for cost, first_order, path in _screened(p, [k for k in kinds if k.ranked_apart]):
        if cost < best.get(path, (math.inf,))[0]:
            best[path] = (cost, first_order)
    for screened_cost, first_order in sorted(best.values(), key=lambda x: x[0]):
        if screened_cost > (1 - PROMISE) * ctx.fit_cost:
            continue
        p.progress(f"refine {first_order.label}")
        eff = refine_effect(ctx, first_order, FIT_SPAN_S, max_nfev=FIT_NFEV)
        fits.append(Fit(eff, ctx.cost_of(ctx.model.with_effects(eff))))
    return fits


SOURCES = (
    Source("input stage", _fitted("input stage")),
    Source("sensors", _fitted("sensors")),
    Source("rider's body", _fitted("rider's body")),
    Source("excitation", _fitted("excitation")),
    Source("element laws", _element_laws),
    Source("structure", _structural),
)


def propose(ctx: Context, characterisation: Characterisation, progress: Callable[[str], None]) -> list[Fit]:
    """Every source's candidates for the context's model, in :data:`SOURCES`' order."""
    fits: list[Fit] = []
    for source in SOURCES:
        fits += source.propose(Proposal(ctx, characterisation, tuple(fits), progress))
    return fits
