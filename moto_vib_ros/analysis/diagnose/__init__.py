"""``moto-vib diagnose``: trace the residual between model and measurement to a physical effect.

1. **Residual by path.** The model runs on the bag's measured inputs, streams aligned by
   ``header.stamp`` on one grid (:class:`~moto_vib_ros.analysis.alignment.AlignedRide`): road -> seat,
   head, force (the full model) and measured seat -> head, force (the rider chain, ``imu_seat``
   realisation). Errors are NRMSE over the 0.5-20 Hz band (zero-phase band-pass of both signals) on a
   held-out final part of the ride.
2. **Characterise** each path's residual (:func:`classify_residual`): residual autocorrelation and
   residual-input cross-correlation with 99 % bounds (as MATLAB ``resid``); multiple coherence with
   the inputs (the linear-coherent share, bias corrected); a dictionary of nonlinear functions of the
   predicted element motions (``e^3``, ``|v| v``, ``v [v > 0]``, ``sign v``) fed through the model,
   fitted on one half and scored on the other (the nonlinear share); narrowband peaks of the
   incoherent spectrum (independent excitation); and the level against the white floor above the
   band (noise). Class: ``linear_coherent``, ``nonlinear``, ``independent_excitation`` or ``noise``.
3. **Trace** it to an effect of :mod:`moto_vib_ros.model.effects`: every candidate is fitted
   (``scipy.optimize``) on the training part; element and structural effects (an element's k, c; a new
   element; a node's mass) are screened first by their first-order (Born) regression and the best refined
   by least squares on the full integration. A candidate is reported only when resolved (95 % interval
   without its null, above the streams' resolution) and significant on the held-out part (``MIN_GAIN`` of
   the cost above noise of the comparisons it changes, paired t over 3 s blocks, BIC); equally good ones
   go to the simpler kind. Added effects are refitted together at the end, and one that only trades off
   is removed.
4. **Report**: ``diagnosis.json``, ``report.md``, figures, and the augmented model YAML; where the verdict
   falls short, where the residual lives (:mod:`.locate`).

Modules: :mod:`.comparisons` (what is compared), :mod:`.residuals` (alignment, predictions per path,
NRMSE), :mod:`.classify` (residual statistics), :mod:`.dictionary` (element and structural dictionaries),
:mod:`.fitters`, :mod:`.element_fits` and :mod:`.structural_fits` (candidate fits), :mod:`.refinement`
(least squares, SIMEX, intervals), :mod:`.judging` (what is reported), :mod:`.selection` (the loop),
:mod:`.locate`, :mod:`.result`, :mod:`.report`, :mod:`.figures`.
"""

from moto_vib_ros.analysis.diagnose.by_regime import diagnose
from moto_vib_ros.analysis.diagnose.report import make_diagnosis_report
from moto_vib_ros.analysis.diagnose.result import DiagnosisResult
from moto_vib_ros.analysis.diagnose.selection import Diagnosis
from moto_vib_ros.analysis.diagnose.settings import DiagnosisError

__all__ = ["Diagnosis", "DiagnosisError", "DiagnosisResult", "diagnose", "make_diagnosis_report"]
