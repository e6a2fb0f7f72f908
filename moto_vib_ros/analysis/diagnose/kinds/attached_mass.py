"""A body on a mount as the diagnosis sees it: screened at each path node over a grid of mounts by filtering
the mass basis's response (no integration), ranked apart from the family's other changes (its three
parameters would crowd that ranking), and not resolved when its mount resonates outside the band."""

from __future__ import annotations

import functools

import numpy as np
from scipy import signal

from moto_vib_ros.analysis.diagnose.context import Context
from moto_vib_ros.analysis.diagnose.dictionary import ElementResponses, StructuralResponses
from moto_vib_ros.analysis.diagnose.first_order import FirstOrder
from moto_vib_ros.analysis.diagnose.kinds.base import Hint, Kind
from moto_vib_ros.model import Model
from moto_vib_ros.model.effects import AttachedMass, Effect

# mounts screened: natural frequencies across the band (8 % apart) and light to heavy damping
MOUNT_FREQUENCIES_HZ = np.geomspace(1.5, 20.0, 35)
MOUNT_DAMPING_RATIOS = (0.05, 0.15, 0.4)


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


def _screen(ctx: Context, lin: Model, regress: FirstOrder, sr: ElementResponses | StructuralResponses
            ) -> list[tuple[float, Effect]]:
    """The best mount for a body at the entry's node: ``[(predicted fit cost, effect)]``.

    A body ``m`` on a mount of frequency ``f`` and damping ratio ``zeta`` pushes its host with ``-m G a``,
    ``G(s) = (2 zeta w s + w^2) / (s^2 + 2 zeta w s + w^2)`` (den Hartog's dynamic mass over ``m``), ``a``
    the host's acceleration. The models are linear and start at rest, so the response to ``G a`` is the
    mass basis's response to ``a`` filtered by ``G`` (bilinear at the analysis rate): one filter per mount
    of the grid, no integration. ``m`` is the one-column regression coefficient's negative (two dot products,
    the cost as :class:`~.first_order.FirstOrder` gives it).
    """
    assert isinstance(sr, StructuralResponses)
    if any(e.name == AttachedMass.name and str(e.target) == str(sr.target) for e in ctx.model.effects):
        return []
    fit = regress.one_column(list(sr.basis["a"]))
    stop = regress.span.stop
    a = [y[:stop] for y in sr.basis["a"].values()]
    best: tuple[float, Effect] | None = None
    for f, zeta, num, den in _mount_filters(ctx.data.fs):
        coef, cost = fit([signal.lfilter(num, den, ak) for ak in a])
        if coef >= 0.0:  # a body's force opposes the host's motion: coefficient -m < 0
            continue
        if best is None or cost < best[0]:
            best = (cost, AttachedMass(str(sr.target), -coef, f, zeta))
    return [best] if best is not None else []


def _outside_band(effect: Effect, band_hz: tuple[float, float]) -> str | None:
    # a body is told from a mass change by its resonance peak; with the peak above the band only the rise of
    # m / (1 - (f / f_n)^2) shows, which the input noise's frequency-dependent bias mimics (a rigid 1.3 x
    # chassis fits as 18.7 kg at 26.5 Hz); below the band the body is decoupled in it
    assert isinstance(effect, AttachedMass)
    if effect.frequency_hz > band_hz[1]:
        return (f"its mount resonates at {effect.frequency_hz:.3g} Hz, above the {band_hz[1]:g} Hz band: its peak "
                "is not seen, and the rise below it is what a mass change of the host and input noise give")
    if effect.frequency_hz < band_hz[0]:
        return f"its mount resonates at {effect.frequency_hz:.3g} Hz, below the band: in it the body is decoupled"
    return None


KIND = Kind(AttachedMass, "structure",
            hints={"mass_kg": Hint(scale=1.0), "frequency_hz": Hint(log=True), "damping_ratio": Hint(log=True)},
            screens="mass", screen=_screen, ranked_apart=True, outside_band=_outside_band)
