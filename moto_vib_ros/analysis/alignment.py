"""The one stream aligner: a ride's streams, each at its own rate, on one uniform grid by ``header.stamp``.

Values are dynamic: the mean is removed from every stream (an IMU's gravity and bias, the force pad's
rider weight, a road's static offset - which moves the vehicle rigidly), so no gravity constant is
assumed. Streams are anti-aliased before the grid (zero-phase Butterworth), road profiles low-passed at
:data:`ROAD_LOWPASS_HZ` (errors in variables: the tyre damper differentiates a profilometer's white
floor), and evaluated as cubic splines of their samples, so a stamp correction (``offset_s``, true
time = stamp - offset) costs no resampling.
"""

from __future__ import annotations

import copy
import math
from collections import OrderedDict
from collections.abc import Sequence

import numpy as np
from scipy import interpolate, signal

from moto_vib_ros import topics as T
from moto_vib_ros.dynamics.simulate import finer_grid
from moto_vib_ros.errors import MotoVibError
from moto_vib_ros.model.effects.wheelbase_delay import MIN_SPEED_M_S
from moto_vib_ros.model.realisation import InputTransform
from moto_vib_ros.model.rear_wheel import rear_contact_times, travelled_distance
from moto_vib_ros.recording.dataset import Ride

ROAD_LOWPASS_HZ = 30.0  # zero-phase low-pass of road inputs (order 8: -0.01 dB at 20 Hz)
FLOOR_BAND_LO_HZ = 25.0  # a stream's white noise floor is read above this
JITTER_TOLERANCE = 1e-3  # sample intervals this uniform (of their median) are a uniform clock
ROAD_TOPICS = (T.ROAD_FRONT, T.ROAD_REAR)
CACHE_BYTES = 64 << 20  # evaluated streams kept, the least recently used dropped first (a fit's span, 64 s at 4 x
# 400 Hz, is 0.8 MB a stream; an hour's integration passes through 1 MB pieces of 46 MB a stream)
# A stream's spline is built over the samples a query needs and this many beyond each end: the not-a-knot end
# conditions' influence falls by 2 - sqrt(3) = 0.27 a knot, to 1e-36 there (the global spline's values)
SPLINE_MARGIN_KNOTS = 64
SPLINE_KEPT_KNOTS = 1 << 18  # a piece up to this long (11 min at 400 Hz, 10 MB) is kept for the next query


class LocalSpline:
    """The cubic spline (not-a-knot, extrapolating) through ``(t, v)``, evaluated as
    :class:`scipy.interpolate.CubicSpline` over all of them would be. A stream of up to
    :data:`SPLINE_KEPT_KNOTS` samples is that spline; a longer one (an hour's) is built over the samples each
    query reaches (and :data:`SPLINE_MARGIN_KNOTS` around them), the last piece kept when it is that short,
    so the stream holds its samples and not the four coefficients per sample of a whole-ride spline."""

    def __init__(self, t: np.ndarray, v: np.ndarray) -> None:
        self.t, self.v = t, v
        self._piece: tuple[int, int, interpolate.CubicSpline] | None = None
        if t.size <= SPLINE_KEPT_KNOTS:
            self._piece = (0, t.size, interpolate.CubicSpline(t, v, extrapolate=True))

    def __call__(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, float)
        piece = self._piece
        if piece is not None and piece[0] == 0 and piece[1] == self.t.size:
            return piece[2](x)
        if x.size == 0:
            return np.zeros(x.shape)
        lo = max(int(np.searchsorted(self.t, np.min(x))) - SPLINE_MARGIN_KNOTS, 0)
        hi = min(int(np.searchsorted(self.t, np.max(x), side="right")) + SPLINE_MARGIN_KNOTS, self.t.size)
        if piece is None or lo < piece[0] or hi > piece[1]:
            piece = (lo, hi, interpolate.CubicSpline(self.t[lo:hi], self.v[lo:hi], extrapolate=True))
            if hi - lo <= SPLINE_KEPT_KNOTS:
                self._piece = piece
        return piece[2](x)


class AlignmentError(MotoVibError):
    """Streams that cannot be put on a common grid, saying what is missing."""


class AlignedRide:
    """``topics`` of ``ride`` on the grid ``t`` (rate ``fs``) over their common span, less ``margin_s``
    at each end (room for stamp corrections). Topics with at most ``min_samples`` samples are left out
    (:attr:`topics` says which are in); ``required`` must all be in."""

    def __init__(self, ride: Ride, fs: float, topics: Sequence[str], *, required: Sequence[str] = (),
                 min_overlap_s: float = 10.0, margin_s: float = 0.0, min_samples: int = 100) -> None:
        self.path = ride.path
        self.fs = float(fs)
        missing = [t for t in required if t not in ride.streams or ride.streams[t].t.size <= min_samples]
        emptied = [t for t in missing if t in ride.emptied]
        if emptied:
            raise AlignmentError(ride.missing(emptied[0]))
        if missing:
            raise AlignmentError(f"{ride.path}: missing topic(s) {', '.join(missing)}; expected "
                                 f"{', '.join(required)} with more than {min_samples} samples each")
        used = [t for t in topics if t in ride.streams and ride.streams[t].t.size > min_samples]
        if not used:
            raise AlignmentError(f"{ride.path}: none of the topics {', '.join(topics)}")
        self.topics = used
        t0 = max(ride.streams[t].t[0] for t in used) + margin_s
        t1 = min(ride.streams[t].t[-1] for t in used) - margin_s
        if t1 - t0 < min_overlap_s:
            raise AlignmentError(f"{ride.path}: the topics overlap for {max(t1 - t0, 0):.1f} s; expected at least "
                                 f"{min_overlap_s:g} s")
        self.t = np.arange(t0, t1, 1.0 / fs)
        self.rates = {t: ride.streams[t].rate_hz for t in used}
        self.means: dict[str, float] = {}
        self._splines: dict[str, LocalSpline] = {}
        for topic in used:
            self._splines[topic] = self._spline(topic, ride.streams[topic].v.astype(float), ride)
        sp = ride.streams.get(T.SPEED)
        self.speed = float(np.median(sp.v)) if sp is not None and sp.v.size else None
        # a speed that varies moves the rear tyre's delay (:mod:`~moto_vib_ros.model.rear_wheel`)
        self.speed_varies = bool(sp is not None and sp.v.size > 1 and np.ptp(sp.v) > 0
                                 and self.speed is not None and self.speed > MIN_SPEED_M_S)
        self._distance: np.ndarray | None = None
        self._cache: OrderedDict[tuple, np.ndarray] = OrderedDict()
        self._cache_bytes = 0
        self._ride = ride
        self._floors: dict[str, float | None] = {}

    def _spline(self, topic: str, v: np.ndarray, ride: Ride) -> LocalSpline:
        """The stream's samples ``v`` conditioned for the grid (road low-pass, anti-alias), mean removed."""
        s = ride.streams[topic]
        if topic in ROAD_TOPICS and s.rate_hz > 2.2 * ROAD_LOWPASS_HZ:
            v = signal.sosfiltfilt(signal.butter(8, ROAD_LOWPASS_HZ, fs=s.rate_hz, output="sos"), v)
        elif s.rate_hz > 2.5 * self.fs:  # anti-alias before the coarser grid
            v = signal.sosfiltfilt(signal.butter(4, 0.4 * self.fs, fs=s.rate_hz, output="sos"), v)
        self.means[topic] = float(np.mean(v))
        return LocalSpline(s.t, v - self.means[topic])

    def with_added_noise(self, topics: Sequence[str], scale: float, rng: np.random.Generator) -> AlignedRide:
        """A copy whose ``topics`` carry extra white noise of ``scale`` times their own floor
        (:meth:`noise_density`), added to the raw samples and conditioned as they were (SIMEX)."""
        out = copy.copy(self)
        out._splines = dict(self._splines)
        out.means = dict(self.means)
        out._cache = OrderedDict()
        out._cache_bytes = 0
        for topic in topics:
            floor = self.noise_density(topic)
            if floor is None or topic not in self._splines:
                continue
            s = self._ride.streams[topic]
            sd = math.sqrt(scale * floor * s.rate_hz / 2)  # one-sided density -> variance of white samples
            out._splines[topic] = out._spline(topic, s.v.astype(float) + rng.normal(0.0, sd, s.v.size), self._ride)
        return out

    @property
    def ride_start(self) -> float:
        """The stamp [s] the ride's times (``from_s`` of a timed effect) count from."""
        return self._ride.start_s

    def has(self, topic: str) -> bool:
        return topic in self._splines

    def grid(self, span: slice | None = None, substeps: int = 1) -> np.ndarray:
        """``t[span]``, or that stretch at ``substeps`` times the grid's rate (every ``substeps``-th point
        one of ``t[span]``): the finer grid the model integrates on."""
        return finer_grid(self.t[span or slice(0, self.t.size)], substeps)

    def at(self, topic: str, offset_s: float = 0.0, span: slice | None = None, substeps: int = 1,
           drift: tuple[float, float] | None = None) -> np.ndarray:
        """``topic`` on ``t[span]`` (at ``substeps`` x its rate, :meth:`grid`) with its stamps corrected by
        ``offset_s`` (true time = stamp - offset) and a clock ``drift = (rate, since_s)`` (stamps gaining
        ``rate`` s/s on the true time from ``since_s``)."""
        span = span or slice(0, self.t.size)
        key = (topic, float(offset_s), span.start or 0, span.stop or self.t.size, substeps, drift)
        hit = self._cache.get(key)
        if hit is not None:
            self._cache.move_to_end(key)
            return hit
        g = self.grid(span, substeps)
        hit = self._splines[topic](g + offset_s if drift is None else g + offset_s + drift[0] * (g - drift[1]))
        if hit.nbytes <= CACHE_BYTES // 8:
            hit.flags.writeable = False  # shared by every caller
            self._cache[key] = hit
            self._cache_bytes += hit.nbytes
            while self._cache_bytes > CACHE_BYTES:
                self._cache_bytes -= self._cache.popitem(last=False)[1].nbytes
        return hit

    def rear_times(self, delay_s: float, span: slice | None = None, substeps: int = 1) -> np.ndarray:
        """The times the front tyre met the road the rear meets at ``t[span]`` (at ``substeps`` x its rate):
        ``delay_s`` earlier at a constant speed; at a varying one a wheelbase of ``delay_s`` x the median
        speed of travelled distance behind (:func:`~moto_vib_ros.model.rear_wheel.rear_contact_times`)."""
        span = span or slice(0, self.t.size)
        if not self.speed_varies:
            return self.grid(span, substeps) - delay_s
        if self._distance is None:
            sp = self._ride.streams[T.SPEED]
            self._distance = travelled_distance(sp.t, sp.v, self.t)
        rear = rear_contact_times(self.t, self._distance, delay_s * float(self.speed), span)  # type: ignore[arg-type]
        if substeps == 1:
            return rear
        return np.interp(self.grid(span, substeps), self.t[span], rear)  # smooth in t: between grid points

    def delayed(self, topic: str, offset_s: float, delay_s: float, span: slice | None = None,
                substeps: int = 1, drift: tuple[float, float] | None = None) -> np.ndarray:
        """``topic`` (stamps corrected by ``offset_s`` and ``drift``, as :meth:`at`) where the rear tyre meets
        it, ``delay_s`` behind at the median speed (:meth:`rear_times`)."""
        if not self.speed_varies:
            return self.at(topic, offset_s - delay_s, span, substeps,
                           None if drift is None else (drift[0], drift[1] + delay_s))
        rear = self.rear_times(delay_s, span, substeps)
        return self._splines[topic](rear + offset_s + (0.0 if drift is None else drift[0] * (rear - drift[1])))

    def true(self, topic: str, inputs: InputTransform, span: slice | None = None, substeps: int = 1) -> np.ndarray:
        """``topic`` at the true sample times the model's input stage gives its stamps, as true values (its
        sensor's gain divided out)."""
        return inputs.true_values(topic, self.at(topic, inputs.stamp_offset(topic), span, substeps,
                                                 inputs.drift(topic)))

    def noise_density(self, topic: str) -> float | None:
        """White noise floor of a stream [unit^2/Hz], read on its samples above the band.

        The median one-sided PSD over 25 Hz .. 0.8 x the stream's Nyquist: the vehicle's response
        falls off above the band, so what is left there is the sensor's own floor (an upper bound
        where real vibration reaches that high). Samples whose stamps are not uniform are first put
        where their stamps say, on a uniform grid of as many points: stamps that jitter about the true
        sample times add a white error x' j the analysis sees (the floor then includes it), while
        stamps that are right leave a smooth signal. ``None`` when the stream is too slow to show it.
        """
        if topic in self._floors:
            return self._floors[topic]
        s = self._ride.streams[topic]
        hi = 0.4 * s.rate_hz
        floor = None
        if hi > 30.0:
            v = s.v.astype(float)
            dt = np.diff(s.t)
            if dt.size and float(np.ptp(dt)) > JITTER_TOLERANCE * float(np.median(dt)):
                # stamps that jitter about the true sample times misplace each value by x' * jitter, an
                # error the raw samples do not show: read the floor of the samples as their stamps place them
                v = interpolate.CubicSpline(s.t, v)(np.linspace(s.t[0], s.t[-1], s.t.size))
            v = v - float(np.mean(v))
            f, P = signal.welch(v, s.rate_hz, nperseg=min(v.size, int(2 * s.rate_hz)))
            # the top of the band: the vehicle's response (and its harmonics) has decayed most there
            sel = (f >= max(FLOOR_BAND_LO_HZ, 0.75 * hi)) & (f <= hi)
            floor = float(np.median(P[sel])) if sel.any() else None
        self._floors[topic] = floor
        return floor
