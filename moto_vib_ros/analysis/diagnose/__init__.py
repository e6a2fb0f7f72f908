"""``moto-vib diagnose``: trace the residual between model and measurement to the effect the model lacks.

A diagnosis is seven stages, each a function of the values the one before made (:mod:`.stages`):

1. **prepare** (:class:`.problem.Problem`): the ride's streams aligned by ``header.stamp`` on one 400 Hz
   grid (:class:`~moto_vib_ros.analysis.alignment.AlignedRide`), split into warm-up, a training part
   and a held-out final part.
2. **evaluate** (:meth:`.problem.Problem.context` -> :class:`.context.Context`, :meth:`~.problem.Problem.errors`):
   the model run on the measured inputs along two paths (:class:`.comparisons.Path`): road -> seat,
   head, force (the full model) and measured seat -> head, force (the rider chain); each
   :class:`.comparisons.Comparison` scored as its NRMSE over the 0.5-20 Hz band (zero-phase band-pass
   of both signals).
3. **characterise** (:meth:`.problem.Problem.characterise` -> :class:`.stages.Characterisation`): each
   path's residual (:func:`.classify.classify_residual`): autocorrelation and cross-correlation with the
   inputs (99 % bounds, as MATLAB ``resid``); multiple coherence with the inputs (the linear share, bias
   corrected); first-order responses to nonlinear functions of the predicted element motions
   (``e^3``, ``|v| v``, ``v [v > 0]``, ``sign v``), fitted on one half and scored on the other (the
   nonlinear share); narrowband peaks of the incoherent spectrum; and the level against what the sensors'
   noise alone leaves. Class: ``linear_coherent``, ``nonlinear``, ``independent_excitation`` or ``noise``.
4. **propose** (:func:`.sources.propose`, one source per family of effects in :data:`.sources.SOURCES`,
   asking that family's kinds, :mod:`.kinds`) -> :class:`.context.Fit`: every candidate fitted on the
   training part; element and structural effects screened first by their first-order (Born) regression
   (:mod:`.first_order`) and the best refined by least squares on the full integration (:mod:`.refinement`,
   in each kind's fit space, :mod:`.fit_space`).
5. **judge** (:class:`.judging.Judge` -> :class:`.stages.Judgement`): refitted with the effects added
   before it, significant on the held-out part (``MIN_GAIN`` of the cost above noise of the comparisons
   it changes, paired t over 3 s blocks), resolved (a 95 % interval without its null, corrected for the
   inputs' noise by SIMEX; above the streams' resolution; no parameter at its bound) and never leaving a
   comparison worse than the model given.
6. **select** (:meth:`.selection.Diagnosis.select` -> :class:`.stages.Choice`): of the candidates that
   pass, the best on the held-out part, the simpler kind among equally good ones, if it lowers the BIC.
   Stages 2-6 repeat while the residual is more than noise.
7. **finalise** (:mod:`.finalise`, :meth:`.selection.Diagnosis.finalise` -> :class:`.result.DiagnosisResult`):
   the added effects refitted together (one that only trades off removed), their joint intervals, the
   accepted set never worse than the model given; the verdict and where the residual left lives
   (:mod:`.locate`). Then, over time (:meth:`.selection.Diagnosis.over_time`): whether one model holds all
   through the ride (:mod:`.stationarity`) and the found parameters over the ride (:mod:`.tracks`).

A ride whose residual changes part-way is diagnosed part by part, as one model of the whole ride
(:mod:`.by_regime`, which :func:`diagnose` is). :mod:`.report` writes ``diagnosis.json``, ``report.md``
and its figures (:mod:`.figures`), and the augmented model YAML. Every threshold is in :mod:`.settings`.

An effect is its physics in :mod:`moto_vib_ros.model.effects` and its kind here (:mod:`.kinds`: fit scales,
resolution, where its candidates come from); adding one is those two modules, each a line in its registry.
"""

from moto_vib_ros.analysis.diagnose.by_regime import diagnose
from moto_vib_ros.analysis.diagnose.report import make_diagnosis_report
from moto_vib_ros.analysis.diagnose.result import DiagnosisResult
from moto_vib_ros.analysis.diagnose.selection import Diagnosis
from moto_vib_ros.analysis.diagnose.settings import DiagnosisError

__all__ = ["Diagnosis", "DiagnosisError", "DiagnosisResult", "diagnose", "make_diagnosis_report"]
