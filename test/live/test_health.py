"""/diagnostics levels: windowed warnings that clear, silent inputs STALE (ERROR when it drives the
model), and a model status that reflects the running NRMSE."""

from __future__ import annotations

from moto_vib_ros import topics as T
from moto_vib_ros.live.health import ERROR, NRMSE_WARN, OK, STALE, WARN, StreamHealth, model_health


def _stream(rejected=0, events=0):
    return {"rate_hz": 100.0, "accepted": 100, "rejected": {"non_finite": rejected} if rejected else {},
            "events": {"gap": events} if events else {}}


def test_a_warning_clears_after_a_clean_window():
    h = StreamHealth(window_s=10.0)
    levels = []
    for t, rejected in ((0, 0), (1, 5), (2, 5), (6, 5), (11.5, 5), (12, 5), (13, 7), (22, 7), (24, 7)):
        out = h.update(t, {T.IMU_SEAT: _stream(rejected)}, {}, {}, T.ROAD_FRONT)
        levels.append(out[T.IMU_SEAT].level)
    # rejections seen at 1 s (they happened in 0-1 s) are older than the window from 11.5 s on
    #                 0   1     2     6     11.5 12  13    22    24
    assert levels == [OK, WARN, WARN, WARN, OK, OK, WARN, WARN, OK]
    assert "2 rejected in the last 10 s" in h.update(25, {T.IMU_SEAT: _stream(9)}, {}, {}, T.ROAD_FRONT)[
        T.IMU_SEAT].message


def test_silent_inputs_are_stale_and_the_driving_one_an_error():
    h = StreamHealth()
    out = h.update(5.0, {T.ROAD_FRONT: _stream()}, {T.ROAD_FRONT: True}, {T.IMU_HEAD: True, T.ROAD_FRONT: True},
                   T.ROAD_FRONT)
    assert out[T.IMU_HEAD].level == STALE and "no sample received" in out[T.IMU_HEAD].message  # a dead IMU
    assert out[T.ROAD_FRONT].level == ERROR
    assert model_health({"seat": 0.1}, 0, out[T.ROAD_FRONT].level).level == ERROR


def test_model_status_follows_the_running_nrmse():
    assert model_health({"seat": 0.1, "head": 0.2, "force": 0.05}, 0, OK).level == OK
    bad = model_health({"seat": 1.5, "head": 0.2, "force": 0.05}, 0, OK)
    assert bad.level == WARN and f"seat 1.50 > {NRMSE_WARN}" in bad.message
    assert model_health({"seat": 0.1}, 3, OK).level == WARN
