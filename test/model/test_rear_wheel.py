"""The rear tyre on the front's track a wheelbase of travel behind, against closed-form kinematics."""

from __future__ import annotations

import numpy as np
import pytest

from moto_vib_ros.model.rear_wheel import MIN_SPACING_M, RearContact, rear_contact_times, travelled_distance

L = 1.25  # wheelbase [m]


def test_constant_speed_is_a_plain_delay() -> None:
    t = np.arange(0.0, 20.0, 1 / 400)
    x = travelled_distance(np.arange(0.0, 21.0, 0.1), np.full(210, 6.5), t)
    np.testing.assert_allclose(x, 6.5 * t, rtol=0, atol=1e-9)
    np.testing.assert_allclose(rear_contact_times(t, x, L), t - L / 6.5, rtol=0, atol=1e-9)


def test_uniform_acceleration_matches_the_quadratic() -> None:
    """v = v0 + a t: x(t') = x(t) - L solved in closed form, t' = (-v0 + sqrt(v0^2 + 2 a (x - L))) / a."""
    v0, a = 4.0, 0.6
    ts = np.arange(0.0, 30.0, 0.05)  # a 20 Hz speed sensor; the trapezoid is exact for a linear speed
    t = np.arange(2.0, 28.0, 1 / 333)
    x = travelled_distance(ts, v0 + a * ts, t)
    np.testing.assert_allclose(x, v0 * t + a * t**2 / 2, rtol=1e-12)
    exact = (-v0 + np.sqrt(v0**2 + 2 * a * (x - L))) / a
    got = rear_contact_times(t, x, L)
    inside = exact >= t[0]
    # linear in x between 3 ms samples: the error is second order, a dt^2 / 8 over v (~1e-7 s)
    np.testing.assert_allclose(got[inside], exact[inside], rtol=0, atol=2e-6)
    delay = t - got
    assert delay[inside][0] > 1.2 * delay[-1]  # the delay shrinks as the speed grows: it is not one delay
    # before the recording the first samples' speed holds
    first = ~inside
    np.testing.assert_allclose(got[first], t[0] - (L - (x[first] - x[0])) / (v0 + a * t[0]), rtol=0, atol=5e-3)


def test_a_standstill_holds_the_rear_contact() -> None:
    ts = np.arange(0.0, 30.0, 0.1)
    v = np.where((ts > 10) & (ts < 20), 0.0, 5.0)
    t = np.arange(1.0, 29.0, 1 / 400)
    x = travelled_distance(ts, v, t)
    got = rear_contact_times(t, x, L)
    still = (t > 10.2) & (t < 19.8)
    assert np.ptp(got[still]) < 1e-6  # the rear tyre stands where it stopped
    assert 10.0 - L / 5 - 0.05 < got[still][0] < 10.0  # which the front passed a wheelbase before the stop
    assert np.all(np.diff(got) >= -1e-9)


def test_negative_speed_noise_counts_as_standstill() -> None:
    ts = np.arange(0.0, 10.0, 0.1)
    x = travelled_distance(ts, np.where(np.arange(ts.size) % 2, -0.05, 0.0), np.arange(0.0, 10.0, 0.01))
    assert np.all(x == 0.0)


def profile(xq: np.ndarray) -> np.ndarray:
    """SYNTHETIC road profile over distance [m]."""
    return 1e-3 * np.sin(2 * np.pi * 0.8 * xq) + 4e-4 * np.sin(2 * np.pi * 3.1 * xq + 1.0)


@pytest.mark.parametrize("rate", [400.0, 1000.0, 5000.0])
def test_live_rear_contact_follows_the_profile_by_distance(rate: float) -> None:
    """Sample by sample, the speed as its latest message (10 Hz): the rear gets z(x - L) of the profile the
    front met, within the speed hold's distance error (a dt_speed / 2 over the delay)."""
    t = np.arange(0.0, 40.0, 1 / rate)
    v_true = 6.0 + 2.0 * np.sin(2 * np.pi * t / 25.0)  # 4 .. 8 m/s, up to 0.5 m/s^2
    x = np.concatenate([[0.0], np.cumsum(0.5 * (v_true[1:] + v_true[:-1]) * np.diff(t))])
    held = np.floor(t * 10) / 10  # the speed message last received
    v_msg = 6.0 + 2.0 * np.sin(2 * np.pi * held / 25.0)
    rc = RearContact()
    rear = np.array([rc.push(float(tk), float(zf), float(vk), L, 0.0)
                     for tk, zf, vk in zip(t, profile(x), v_msg, strict=True)])
    ok = x > L + 1.0
    exact = profile(x - L)
    slope = 2 * np.pi * (0.8 * 1e-3 + 3.1 * 4e-4)  # the profile's largest slope [m/m]
    err = np.abs(rear[ok] - exact[ok])
    assert err.max() < slope * 0.03, err.max()  # a 3 cm distance error at most (the speed held 0.1 s)
    assert len(rc._hist) < L / (v_true.min() / rate) + 10


def test_live_rear_contact_memory_is_bounded_when_stopped() -> None:
    rc = RearContact()
    for k in range(200_000):  # 40 s at 5 kHz, standing still after 1 s
        t = k / 5000
        rc.push(t, 0.0, 3.0 if t < 1.0 else 0.0, L, 0.0)
    assert len(rc._hist) <= L / MIN_SPACING_M + 2


def test_live_time_delay_without_a_speed() -> None:
    rc = RearContact()
    t = np.arange(0.0, 5.0, 1 / 400)
    z = np.sin(2 * np.pi * 1.3 * t)
    rear = np.array([rc.push(float(a), float(b), None, L, 0.19) for a, b in zip(t, z, strict=True)])
    ok = t > 0.2
    np.testing.assert_allclose(rear[ok], np.interp(t[ok] - 0.19, t, z), rtol=0, atol=1e-12)
    assert rc.push(5.0, 7.0, None, None, 0.0) == 7.0 and not rc._hist
