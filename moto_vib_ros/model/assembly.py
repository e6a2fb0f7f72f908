"""Assembly of the paper's eq. (1), ``M z'' + C z' + K z = Bk u + Bc u'``, from a model's netlist with its
linear effects applied (the ``linear`` stage of :mod:`moto_vib_ros.model.realisation`).

Erratum (eq. 5 of the paper): the printed impedance matrix has diagonals ``m s^2 - c s - k`` and
couplings ``+(c s + k)``, and rows 8-9 put terms in the wrong columns. The physical matrix,
assembled here from the elements, is ``M s^2 + C s + K`` with diagonals ``m_i s^2 + (sum c) s +
(sum k)`` and couplings ``-(c s + k)``; node 8 couples to node 7 through element 8 and node 9 to
node 8 through element 9. See docs/paper_errata.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from moto_vib_ros.model.netlist import Model


@dataclass(frozen=True)
class Matrices:
    """Assembled eq. (1): ``M z'' + C z' + K z = Bk u + Bc u'``.

    ``M, C, K`` are (n, n) in kg, N s/m, N/m; ``Bk`` (n, m) in N/m and ``Bc`` (n, m) in N s/m map the
    road displacements ``u`` (m) and velocities to forces.
    """

    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    Bk: np.ndarray
    Bc: np.ndarray
    node_names: tuple[str, ...]
    input_names: tuple[str, ...]


def assemble(model: Model) -> Matrices:
    """Build M, C, K, Bk, Bc from the element list (physically signed; corrects eq. 5's printed signs).

    The model's ``linear`` effects (e.g. ``rider_mass_scale``) are applied first; effects of the other
    stages do not change these matrices (see :mod:`moto_vib_ros.model.realisation`).
    """
    from moto_vib_ros.model.realisation import linear_part

    model = linear_part(model)
    n, m = len(model.nodes), len(model.inputs)
    node_idx = {name: i for i, name in enumerate(model.node_names)}
    input_idx = {name: j for j, name in enumerate(model.input_names)}
    M = np.diag(model.masses).astype(float)
    K = np.zeros((n, n))
    C = np.zeros((n, n))
    Bk = np.zeros((n, m))
    Bc = np.zeros((n, m))
    for e in model.elements:
        a = node_idx[e.a]
        if e.b in node_idx:
            b = node_idx[e.b]
            for mat, val in ((K, e.stiffness), (C, e.damping)):
                mat[a, a] += val
                mat[b, b] += val
                mat[a, b] -= val  # coupling -(c s + k): erratum 1, eq. (5) prints +(c s + k)
                mat[b, a] -= val
        else:
            j = input_idx[e.b]
            K[a, a] += e.stiffness
            C[a, a] += e.damping
            Bk[a, j] += e.stiffness
            Bc[a, j] += e.damping
    return Matrices(M, C, K, Bk, Bc, model.node_names, model.input_names)


