"""Candidate sources: one per family of effects, each turning a :class:`~.stages.Proposal` into fitted
candidates (:class:`~.fitters.Fit`). :data:`SOURCES` is the registry, in the order they are asked; a new
family of effects is its effect modules plus one source here.

Families: the ride's input stage (a wheelbase delay), the sensors (stamp offsets and clocks, gains,
low-pass filters), the rider's body (a mass scale), sources of excitation (engine harmonics at the
residual's narrowband peaks), element laws (screened to first order, the best integrated), and
structural changes (an element's k and c, an element the model lacks, a node's mass, a body on a mount).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from moto_vib_ros.analysis.diagnose.element_fits import screen_element_effects
from moto_vib_ros.analysis.diagnose.fitters import (
    Context,
    Fit,
    fit_engine_harmonics,
    fit_rider_mass_scale,
    fit_sensor_gains,
    fit_sensor_lowpasses,
    fit_sensor_time_offsets,
    fit_wheelbase_delay,
)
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
from moto_vib_ros.analysis.diagnose.structural_fits import screen_attached_bodies, screen_structural_effects

__all__ = ["SOURCES", "Source", "propose"]


@dataclass(frozen=True)
class Source:
    """One family's candidates."""

    family: str
    propose: Callable[[Proposal], list[Fit]]


def _input_stage(p: Proposal) -> list[Fit]:
    p.progress("wheelbase delay")
    f = fit_wheelbase_delay(p.ctx)
    return [f] if f else []


def _sensors(p: Proposal) -> list[Fit]:
    p.progress("sensor time offsets")
    fits = fit_sensor_time_offsets(p.ctx)
    p.progress("sensor gains")
    fits += fit_sensor_gains(p.ctx)
    p.progress("sensor low-pass filters")
    return fits + fit_sensor_lowpasses(p.ctx)


def _body(p: Proposal) -> list[Fit]:
    p.progress("rider mass")
    f = fit_rider_mass_scale(p.ctx)
    return [f] if f else []


def _excitation(p: Proposal) -> list[Fit]:
    road = p.characterisation.stats.get("road_to_seat")
    if road is None or not road.peaks_hz:
        return []
    p.progress("engine harmonics")
    return fit_engine_harmonics(p.ctx, road.peaks_hz)


def _element_laws(p: Proposal) -> list[Fit]:
    """Element effects screened to first order; those that promise the gain selection asks for and could beat
    what is found already are ranked by a short integrated fit each (first order underrates a strong
    nonlinearity: it ranks, it does not measure), and the best is refined in full."""
    ctx = p.ctx
    p.progress("element effects")
    screened = screen_element_effects(ctx, list(p.characterisation.elements))
    best_other = min((f.cost_fit for f in p.found), default=math.inf)
    seen: set[tuple[str, str]] = set()
    promising = []
    for screened_cost, eff in screened:  # best first; an element screened on both paths counts once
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
    ctx, char = p.ctx, p.characterisation
    p.progress("structural changes")
    fits = []
    seen: set[tuple[str, str]] = set()
    per_path: dict[str, int] = {}
    for _, first_order, path in screen_structural_effects(ctx, list(char.elements), list(char.structural)):
        key = (first_order.name, str(first_order.target))
        if key in seen or per_path.get(path, 0) == STRUCTURAL_CANDIDATES:
            continue
        seen.add(key)
        per_path[path] = per_path.get(path, 0) + 1
        p.progress(f"refine {first_order.label}")
        eff = refine_effect(ctx, first_order, FIT_SPAN_S, max_nfev=FIT_NFEV)
        fits.append(Fit(eff, ctx.cost_of(ctx.model.with_effects(eff))))
    for screened_cost, first_order, _ in screen_attached_bodies(ctx, list(char.structural)):
        if screened_cost > (1 - PROMISE) * ctx.fit_cost:
            continue
        p.progress(f"refine {first_order.label}")
        eff = refine_effect(ctx, first_order, FIT_SPAN_S, max_nfev=FIT_NFEV)
        fits.append(Fit(eff, ctx.cost_of(ctx.model.with_effects(eff))))
    return fits


SOURCES = (
    Source("input stage", _input_stage),
    Source("sensors", _sensors),
    Source("rider's body", _body),
    Source("excitation", _excitation),
    Source("element laws", _element_laws),
    Source("structure", _structural),
)


def propose(ctx: Context, characterisation: Characterisation, progress: Callable[[str], None]) -> list[Fit]:
    """Every source's candidates for the context's model, in :data:`SOURCES`' order."""
    fits: list[Fit] = []
    for source in SOURCES:
        fits += source.propose(Proposal(ctx, characterisation, tuple(fits), progress))
    return fits
