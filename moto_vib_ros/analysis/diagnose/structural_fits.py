"""Structural and parametric effects (an element's ``k``/``c`` changed, an element the model lacks, a node's
mass changed, a body the model lacks on a mount): screened by first-order fits of the structural dictionary,
the best refined by least squares on the full (linear) integration."""

from __future__ import annotations

import functools

import numpy as np
from scipy import signal

from moto_vib_ros.analysis.diagnose.dictionary import ElementResponses, StructuralResponses
from moto_vib_ros.analysis.diagnose.element_fits import FirstOrder
from moto_vib_ros.analysis.diagnose.fitters import Context
from moto_vib_ros.model.effects import AttachedMass, Effect, ElementChange, MassChange, MissingElement
from moto_vib_ros.model.realisation import linear_part

MIN_FACTOR = 0.05  # a first-order change below -95 % is outside what a first-order fit can rank
# mounts screened: natural frequencies across the band (8 % apart) and light to heavy damping
MOUNT_FREQUENCIES_HZ = np.geomspace(1.5, 20.0, 35)
MOUNT_DAMPING_RATIOS = (0.05, 0.15, 0.4)


def _already_changed(ctx: Context) -> set[tuple[str, str]]:
    return {(e.name, str(e.target)) for e in ctx.model.effects}


def screen_structural_effects(ctx: Context, elements: list[ElementResponses],
                              dictionaries: list[StructuralResponses]) -> list[tuple[float, Effect, str]]:
    """First-order fits of every structural change: (predicted fit cost, effect, path realisation), best
    first (the cost as :func:`~.element_fits.screen_element_effects` gives it, so the two rank together; a
    change screened on the rider path is credited there only, so paths are best compared within).

    An element's k and c are regressed on the element dictionary's ``e`` and ``v`` responses (the same Born
    responses, made once); new elements and masses on the structural dictionary.
    """
    regress = FirstOrder(ctx)
    lin = linear_part(ctx.model)
    done = _already_changed(ctx)
    netlist = {e.name for e in ctx.model.elements}  # an added element is not changed again
    out: list[tuple[float, Effect, str]] = []
    for er in elements:
        if er.element not in netlist or (ElementChange.name, er.element) in done:
            continue
        el = lin.element(er.element)
        coef, c = regress.of(er.basis)(("e", "v"))
        fk = 1 + coef[0] / el.stiffness if el.stiffness > 0 else 1.0
        fc = 1 + coef[1] / el.damping if el.damping > 0 else 1.0
        if fk > MIN_FACTOR and fc > MIN_FACTOR:
            out.append((c, ElementChange(er.element, float(fk), float(fc)), er.path))
    for sr in dictionaries:
        lsq = regress.of(sr.basis)
        if sr.kind == "pair":
            lower, upper = sr.target
            pair = (upper, lower) if lower in lin.input_names else (lower, upper)  # listed as elements are
            if (MissingElement.name, f"{pair[0]}-{pair[1]}") in done:
                continue
            coef, c = lsq(("e", "v"))
            if coef[0] < 0 or coef[1] < 0:  # a negative part is no element: the other part alone
                part = "e" if coef[0] >= coef[1] * 1e3 else "v"
                coef1, c = lsq((part,))
                if coef1[0] <= 0:
                    continue
                coef = np.array([coef1[0], 0.0]) if part == "e" else np.array([0.0, coef1[0]])
            out.append((c, MissingElement(pair, float(coef[0]) if coef[0] > 0 else None,
                                          float(coef[1]) if coef[1] > 0 else None), sr.path))
        else:
            node = str(sr.target)
            if (MassChange.name, node) in done:
                continue
            coef, c = lsq(("a",))
            factor = 1 - coef[0] / lin.masses[lin.node_index(node)]  # the inertia force is -dm a
            if factor > MIN_FACTOR:
                out.append((c, MassChange(node, float(factor)), sr.path))
    out.sort(key=lambda x: x[0])
    return out


@functools.lru_cache(maxsize=4)
def _mount_filters(fs: float) -> list[tuple[float, float, np.ndarray, np.ndarray]]:
    """``(f, zeta, b, a)`` of G for every mount of the grid, bilinear at ``fs`` (made once per rate)."""
    out = []
    for f in MOUNT_FREQUENCIES_HZ:
        w = 2 * np.pi * float(f)
        for zeta in MOUNT_DAMPING_RATIOS:
            num, den = signal.bilinear([2 * zeta * w, w * w], [1.0, 2 * zeta * w, w * w], fs)
            out.append((float(f), zeta, num, den))
    return out


def screen_attached_bodies(ctx: Context, dictionaries: list[StructuralResponses]
                           ) -> list[tuple[float, Effect, str]]:
    """First-order fits of a body on a mount at each path node: (predicted fit cost, effect, path), the best
    per path.

    A body ``m`` on a mount of frequency ``f`` and damping ratio ``zeta`` pushes its host with ``-m G a``,
    ``G(s) = (2 zeta w s + w^2) / (s^2 + 2 zeta w s + w^2)`` (den Hartog's dynamic mass over ``m``), ``a``
    the host's acceleration. The models are linear and start at rest, so the response to ``G a`` is the
    mass basis's response to ``a`` filtered by ``G`` (bilinear at the analysis rate): one filter per mount
    of the grid, no integration. ``m`` is the one-column regression coefficient's negative (two dot products,
    the cost as :class:`~.element_fits.FirstOrder` gives it).
    """
    regress = FirstOrder(ctx)
    done = _already_changed(ctx)
    fs = ctx.data.fs
    stop = regress.span.stop
    best: dict[str, tuple[float, Effect, str]] = {}
    for sr in dictionaries:
        if sr.kind != "mass" or (AttachedMass.name, str(sr.target)) in done:
            continue
        fit = regress.one_column(list(sr.basis["a"]))
        a = [y[:stop] for y in sr.basis["a"].values()]
        for f, zeta, num, den in _mount_filters(fs):
            coef, cost = fit([signal.lfilter(num, den, ak) for ak in a])
            if coef >= 0.0:  # a body's force opposes the host's motion: coefficient -m < 0
                continue
            if cost < best.get(sr.path, (np.inf,))[0]:
                best[sr.path] = (cost, AttachedMass(str(sr.target), -coef, f, zeta), sr.path)
    return sorted(best.values(), key=lambda x: x[0])
