"""The block sandwich's two corrections for few informative blocks: each block's residual as if the block
were left out of the fit (CR3), and each contrast's Satterthwaite degrees of freedom (Bell & McCaffrey 2002;
Imbens & Kolesar 2016). :func:`.refinement.joint_parameter_intervals` builds the intervals from them."""

from __future__ import annotations

import numpy as np

from moto_vib_ros.analysis.diagnose.settings import CR3_MAX_LEVERAGE

__all__ = ["block_dof", "left_out_score"]


def block_dof(gram: np.ndarray, contrasts: np.ndarray) -> np.ndarray:
    """Satterthwaite degrees of freedom of the block sandwich's variance of each contrast (a column of
    ``contrasts``): ``(sum_b w_b)^2 / sum_b w_b^2`` with ``w_b = c' gram_b c`` the block's share of the variance
    under equal noise (Bell & McCaffrey 2002; Imbens & Kolesar 2016). Blocks - 1 when the blocks share a
    parameter's information equally; fewer when a few blocks carry it (a clock rate, by its end blocks)."""
    w = np.einsum("ip,bpq,iq->bi", contrasts.T, gram, contrasts.T)
    dof = np.sum(w, axis=0) ** 2 / np.maximum(np.sum(w**2, axis=0), 1e-300)
    return np.clip(dof, 1.0, max(gram.shape[0] - 1, 1))


def left_out_score(A: np.ndarray, bread: np.ndarray, A_b: np.ndarray, s_b: np.ndarray) -> np.ndarray:
    """Block ``b``'s score ``J_b' (I - H_bb)^-1 r_b`` with its residual as if the block were left out of the fit
    (CR3, the jackknife's linear form: Bell & McCaffrey 2002), by Woodbury ``A (A - A_b)^-1 s_b`` from the
    block's Gram ``A_b = J_b' J_b`` and plain score ``s_b = J_b' r_b`` (``A = J' J``, ``bread`` its
    pseudo-inverse). A block that carries nearly all of some parameter's information (leverage above
    CR3_MAX_LEVERAGE) keeps its plain score: left out, that parameter is not determined."""
    leverage = float(np.max(np.linalg.eigvals(bread @ A_b).real, initial=0.0))
    if leverage >= CR3_MAX_LEVERAGE:
        return s_b
    return A @ np.linalg.lstsq(A - A_b, s_b, rcond=None)[0]  # least squares: a parameter no residual sees
