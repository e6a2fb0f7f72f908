"""What sensor noise alone leaves in a held-out cost (``Problem.noise_cost``), and the choice between
candidates by the cost above it (``Problem.excess_block_costs``).

A band-passed white noise of one-sided density N keeps ``N * integral |H|^4 df`` of power (the filter runs
forward and back): checked against the band-passed noise itself, and against the Butterworth's analytic
noise bandwidth (a flat 0.5-20 Hz band overstates a white floor by 11 %, and a floor rising with frequency
more). On a SYNTHETIC ride of the
test plant (its own M, C, K, exact steady state, its own sensor noise) the model given is the plant, so its
held-out residual is the sensors' noise alone, and its held-out cost is what the noise-only cost predicts."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from moto_vib_ros import topics as T
from moto_vib_ros.analysis.diagnose.kinds.searches import bandpass_gain
from moto_vib_ros.analysis.diagnose.problem import Problem
from moto_vib_ros.analysis.diagnose.residuals import band_filter, band_power_gain, band_response, bandpass
from moto_vib_ros.analysis.diagnose.settings import BAND_HZ
from moto_vib_ros.model import load_model
from moto_vib_ros.recording.dataset import load_bag

from support.effect_plants import PLANT_RATE_HZ, shifted, steady_state_plant, write_ride
from support.plants import MultiSine, Plant


@pytest.mark.parametrize("fs", [200.0, 400.0])
def test_band_passed_white_noise_keeps_the_integral_of_the_power_gain(fs):
    rng = np.random.default_rng(3)
    sigma = 0.05
    x = rng.normal(0.0, sigma, int(2000 * fs))
    density = 2 * sigma**2 / fs  # one-sided [unit^2/Hz]
    f = np.linspace(0.0, fs / 2, 200_001)
    _, h = signal.sosfreqz(band_filter(fs).sos, f, fs=fs)  # scipy's evaluation of the same sections
    assert np.array_equal(band_response(f, fs), h)
    for fx in f[::20_000]:  # one frequency at a time, as the engine-harmonic search asks
        assert bandpass_gain(fx, fs) == float(np.abs(signal.sosfreqz(band_filter(fs).sos, [fx], fs=fs)[1][0]) ** 2)
    expected = density * np.trapezoid(band_power_gain(f, fs), f)
    assert float(np.mean(bandpass(x, fs) ** 2)) == pytest.approx(expected, rel=0.02)
    # its noise bandwidth: a Butterworth band-pass of a wide band from a prototype of order n = 4 keeps
    # (2n - 1) / 2n * (pi / 2n) / sin(pi / 2n) = 0.898 of the flat band 0.5-20 Hz (forward and back)
    n = 4
    ratio = (2 * n - 1) / (2 * n) * (np.pi / (2 * n)) / np.sin(np.pi / (2 * n))
    assert expected / (density * (BAND_HZ[1] - BAND_HZ[0])) == pytest.approx(ratio, rel=0.01)


def test_the_held_out_cost_of_the_true_model_is_its_noise_only_cost(tmp_path):
    rng = np.random.default_rng(41)
    plant = Plant.paper()
    front = MultiSine.random(rng, f_lo=0.4, f_hi=22.0, n=90, rms_m=4e-3)
    rear = shifted(front, 0.15)
    t = np.arange(0.0, 50.0, 1.0 / PLANT_RATE_HZ)
    rates = {T.ROAD_FRONT: 250.0, T.ROAD_REAR: 250.0, T.IMU_SEAT: 400.0, T.IMU_HEAD: 200.0, T.SEAT_FORCE: 400.0}
    bag = write_ride(tmp_path / "ride", plant, steady_state_plant(plant, front, rear, t), t, front, rear, rates, 41,
                     label="noise-only cost test ride")
    model = load_model()
    p = Problem(load_bag(bag), model)
    ctx = p.context(model)
    per = p.holdout_block_costs_by_comparison(ctx)
    for key, blocks in per.items():
        noise = p.noise_cost(ctx, key)
        se = float(np.std(blocks, ddof=1) / np.sqrt(blocks.size))
        # the noise-only cost is an estimate from the streams' floors: within 3 standard errors of the
        # blocks or 10 %
        assert abs(float(np.mean(blocks)) - noise) <= max(3 * se, 0.1 * noise), (str(key), blocks.mean(), noise)
    excess = p.excess_block_costs(ctx)
    assert abs(float(np.mean(excess))) <= 0.1 * p.holdout_cost(ctx)
