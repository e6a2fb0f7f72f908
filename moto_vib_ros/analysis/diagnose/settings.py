"""The diagnosis's settings: analysis band and rate, the split of a ride, and the selection thresholds."""

from __future__ import annotations

from moto_vib_ros import topics as T
from moto_vib_ros.analysis.diagnose.comparisons import Comparison, Path
from moto_vib_ros.errors import MotoVibError
from moto_vib_ros.model.effects import EFFECT_TYPES

ANALYSIS_RATE_HZ = 400.0
# the model integrates at 4 x the analysis rate (1.6 kHz) on the inputs' splines: first-order hold on the 400 Hz
# grid delays the road -> seat prediction by up to 140 us (the seat node's 2022 /s mode) and loses 0.8 % at 20 Hz
# (measured against the exact steady state); at 1.6 kHz 0.9 us and 0.05 %
INTEGRATION_SUBSTEPS = 4
BAND_HZ = T.MODEL_BAND_HZ
WARMUP_S = 4.0  # the model starts from rest; the first seconds are its transient, not a residual
TRAIN_FRACTION = 0.6
FIT_SPAN_S = 60.0  # training seconds used inside the fits (each evaluation integrates this long)
NONLINEAR_FIT_SPAN_S = 30.0  # ... and inside the nonlinear least squares of element effects
QUICK_FIT_SPAN_S = 10.0  # ... and in the short integrated fits that rank element candidates
CLASSIFY_SPAN_S = 120.0  # seconds used by the residual statistics (29 half-overlapping 8 s segments)
CLASSIFY_SEGMENT_S = 8.0  # Welch segment of the residual spectra (0.125 Hz bins)
MIN_GAIN = 0.1  # an effect must remove 10 % of the held-out cost above noise of the comparisons it changes
SIGNIFICANCE_T = 3.0  # ... and the held-out 3 s blocks' costs with a paired t of at least 3
PROMISE = 0.025  # a candidate is checked on the held-out part when it lowers the whole fit cost by 2.5 %
MAX_EFFECTS = 3
REFINE_CANDIDATES = 3  # distinct screened element effects integrated and refined per round
STRUCTURAL_CANDIDATES = 3  # distinct screened structural changes refined per round and path (linear: cheap)
AT_BOUND = 0.03  # a fitted value within 3 % of its parameter's bound, or an interval reaching it, is not found
NOISE_COST_POINTS = 2000  # log-spaced frequencies a noise-only cost is integrated over (0.05-100 Hz)
TIE = 0.02  # held-out costs within 2 % are equally good whatever the noise: the simpler explanation is taken
WORSE_T = 2.0  # a comparison is left worse when its held-out blocks' cost rises by 2 standard errors (and TIE)
CHECKED_CANDIDATES = 5  # best fits per round checked for significance and on the held-out part
CHECK_WITHIN = 1.5  # ... those whose fit cost is within this factor of the best one's
REPORTED_CANDIDATES = 8  # best fits of a round the report lists beside the one accepted
ELEMENT_SCREEN_MARGIN = 1.2  # a first-order element fit is integrated when within 20 % of the best integrated fit
QUICK_FIT_NFEV = 4  # least-squares evaluations of the short fits that rank element candidates
NONLINEAR_FIT_NFEV = 8  # ... of the refinement of the element candidate ranked best
FIT_NFEV = 12  # ... of every other refinement (structural changes, reduced and joint refits)
MIN_FACTOR = 0.05  # a first-order change of a mass or an element below -95 % is outside what it can rank
# Intervals and the input-noise correction (refinement.py)
LEVEL = 0.95  # of every interval
INTERVAL_BLOCK_S = 3.0  # the residual's correlation time is ~2 s (the band's low edge): blocks a little longer
CR3_MAX_LEVERAGE = 0.95  # a block holding more of a parameter's information keeps its plain sandwich score
SUB = 4  # least squares on every 4th sample of the 400 Hz grid: 100 Hz, five times the band's upper edge
SIMEX_SCALES = (1.0, 2.0)  # added input noise variance, in units of the measured floor
SIMEX_REPLICATES = 4
# element-law candidates are not corrected, the accepted laws are (each replicate integrates the law:
# benchmarks/element_law_coverage.py measures what correcting them buys and costs)
SIMEX_ELEMENT_LAWS = False
SIMEX_ACCEPTED_LAWS = True
DRIFT_BAND_HZ = (0.1, 0.45)  # under the band: where the sensors' drift is read on the residual
DRIFT_SEGMENT_S = 16.0  # ... with Welch segments this long (0.0625 Hz bins, six of them there)
DRIFT_EVIDENT = 3.0  # ... and counted when the residual there is this far above the white floors (median)
NOISE_FLOOR_RATIO = 1.5  # in-band residual PSD / the PSD sensor noise alone leaves (mean): below it, noise
EVIDENT_EXCESS_RATIO = 10 * NOISE_FLOOR_RATIO  # ... and from this far above it never noise, structure or not
MIN_SHARE = 0.2  # a component must carry this share of the residual power to name the class
HELD_OUT_STRUCTURE = 0.05  # held-out share of the whole residual power the nonlinear dictionary adds
NONLINEAR_MIN_SHARE = 0.1  # held-out share beyond the linear dictionary that names a residual nonlinear
OUTPUTS = ("seat", "head", "force")
# the residual paths the report names, each one comparison
PATHS = {"road_to_seat": Comparison(Path.ROAD, "seat"), "seat_to_head": Comparison(Path.RIDER, "head"),
         "seat_to_force": Comparison(Path.RIDER, "force"), "road_to_head": Comparison(Path.ROAD, "head"),
         "road_to_force": Comparison(Path.ROAD, "force")}
PRIOR = tuple(EFFECT_TYPES)  # the order equally good explanations are preferred in (the registry's)
MODEL_OUTPUT = {"seat": "acc.{seat}", "head": "acc.{head}", "force": "seat_force"}


class DiagnosisError(MotoVibError):
    """A bag that cannot be diagnosed, saying what is missing."""
