"""Integration of element effects against an independent RK4 plant, batch and streaming."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from moto_vib_ros.dynamics.nonlinear import EffectStepper, simulate_model
from moto_vib_ros.model import load_model
from moto_vib_ros.model.effects import AsymmetricDamping, CoulombFriction, ProgressiveStiffness

from support.effect_plants import PLANT_RATE_HZ, rk4_plant, shifted
from support.plants import MultiSine


@pytest.mark.parametrize("effect,tension,rate,tol", [
    (AsymmetricDamping("rear_suspension", 2000.0, 8000.0),
     lambda e, v: ((2000.0 if v < 0 else 8000.0) - 4000.0) * v, 400.0, 0.15),  # measured 0.08
    (ProgressiveStiffness("rear_suspension", 0.0004), lambda e, v: 60000.0 * e**3 / 0.0004**2, 1000.0, 0.05),
    # stiff tissue on a 2 kg seat: a held tension alone was 0.52 of the effect off, the FOH ramp 0.03
    (ProgressiveStiffness("buttocks", 0.0003), lambda e, v: 49340.0 * e**3 / 0.0003**2, 400.0, 0.1),
    # the same transition velocity (2 mm/s): the integrator sub-steps to v_t m / F = 0.3 ms
    (CoulombFriction("rear_suspension", 80.0, 0.002), lambda e, v: 80.0 * np.tanh(v / 0.002), 1000.0, 0.3),
    # friction on the 2 kg seat node: sub-steps of v_t m / F = 0.17 ms at a 400 Hz sensor rate
    # (the plant's RK4 at 8 kHz: at 2 kHz the law's slope on that node is past RK4's stability bound)
    (CoulombFriction("seat_cushion", 60.0, 0.005), lambda e, v: 60.0 * np.tanh(v / 0.005), 400.0, 0.3),
])
def test_element_effects_match_an_independent_rk4_plant(effect, tension, rate, tol):
    """SYNTHETIC: FOH + fed-back forces at the sensor rate vs RK4 at 2 kHz (8 kHz for the light seat node) in
    other coordinates."""
    model = load_model()
    rng = np.random.default_rng(5)
    front = MultiSine.random(rng, f_lo=0.4, f_hi=18.0, n=60, rms_m=4e-3)
    rear = shifted(front, 0.15)
    plant_rate = 8000.0 if effect.element == "seat_cushion" else PLANT_RATE_HZ
    t_fine = np.arange(0.0, 20.0, 1.0 / plant_rate)
    ref = rk4_plant(model, front, rear, t_fine, effect.element, tension, rate_hz=plant_rate)
    factor = round(plant_rate / rate)
    t = t_fine[::factor]
    res = simulate_model(model.with_effects(effect), t, np.column_stack([front(t), rear(t)]),
                         ["acc.seat", "acc.head"])
    lin = simulate_model(model, t, np.column_stack([front(t), rear(t)]), ["acc.seat", "acc.head"])
    keep = t > 3.0  # both start from rest
    sos = signal.butter(4, 20.0, fs=rate, output="sos")
    for name, key in (("acc.seat", "seat"), ("acc.head", "head")):
        truth = signal.sosfiltfilt(sos, ref[key][::factor])[keep]
        err = np.std(signal.sosfiltfilt(sos, res[name])[keep] - truth) / np.std(truth)
        effect_size = np.std(signal.sosfiltfilt(sos, lin[name])[keep] - truth) / np.std(truth)
        assert effect_size > 0.02  # the effect is visible ...
        print(f"{effect.name} {effect.element} {name}: error {err / effect_size:.3f} of the effect")
        assert err < tol * effect_size, (name, err, effect_size)  # ... and integrated to within tol of it


def test_stepper_modal_steps_equal_cached_matrices_under_jitter():
    """Wall-clock jitter (every sub-step length new): the stepper advances mode by mode; forced to build
    the FOH matrices for every length instead, it gives the same outputs (two implementations of one
    recursion, predictor and corrector included)."""
    model = load_model().with_effects(AsymmetricDamping("rear_suspension", 2500.0, 6000.0),
                                      ProgressiveStiffness("buttocks", 1.5e-3))
    rng = np.random.default_rng(8)
    t = 10.0 + np.cumsum(rng.uniform(0.7, 1.3, 1500) / 400.0)
    road = MultiSine.random(rng, rms_m=3e-3)
    u = np.column_stack([road(t), road(t - 0.18)])
    modal = EffectStepper(model, outputs=["acc.seat", "acc.head", "seat_force"])
    matrices = EffectStepper(model, outputs=["acc.seat", "acc.head", "seat_force"])
    matrices._discrete.always_build = True  # white box: the other path of the same step
    ya = np.array([modal.reset(t[0], u[0])] + [modal.step(t[k], u[k]) for k in range(1, t.size)])
    yb = np.array([matrices.reset(t[0], u[0])] + [matrices.step(t[k], u[k]) for k in range(1, t.size)])
    assert len(modal._discrete) == 0 and len(matrices._discrete) > 0
    rel = np.abs(ya - yb) / np.abs(yb).max(axis=0)
    # Rounding-level but where the progressive law's contact onset magnifies a 1e-13 state difference
    # (one sample reaches 7e-8, 1 % of them 2e-9); it decays afterwards instead of growing.
    assert np.median(rel) < 1e-11 and rel.max() < 1e-6 and rel[-100:].max() < 1e-10


def test_stepper_equals_batch_with_irregular_stamps():
    model = load_model().with_effects(AsymmetricDamping("rear_suspension", 2500.0, 6000.0))
    rng = np.random.default_rng(3)
    road = MultiSine.random(rng, rms_m=3e-3)
    t = np.cumsum(rng.uniform(0.8, 1.2, 3000) / 500.0)
    u = np.column_stack([road(t), road(t - 0.18)])
    st = EffectStepper(model, outputs=["acc.seat"], max_step_s=1 / 800)
    y = np.array([st.reset(t[0], u[0])[0]] + [st.step(t[k], u[k])[0] for k in range(1, t.size)])
    tu = np.arange(t[0], t[-1], 1 / 2000.0)
    ref = simulate_model(model, tu, np.column_stack([np.interp(tu, t, u[:, 0]), np.interp(tu, t, u[:, 1])]),
                         ["acc.seat"], max_step_s=1 / 2000.0)
    yi = np.interp(tu, t, y)
    keep = tu > tu[0] + 1.0
    assert np.std(yi[keep] - ref["acc.seat"][keep]) < 0.02 * np.std(ref["acc.seat"][keep])


@pytest.mark.parametrize("effects,mode", [
    ((AsymmetricDamping("rear_suspension", 2000.0, 8000.0),), "road"),
    ((ProgressiveStiffness("buttocks", 0.0003), CoulombFriction("rear_suspension", 80.0)), "road"),
    # two laws on one element, and a rider-side element driven by the seat
    ((AsymmetricDamping("rear_suspension", 3000.0, 7000.0), ProgressiveStiffness("rear_suspension", 0.002),
      CoulombFriction("rear_suspension", 40.0)), "road"),
    ((ProgressiveStiffness("buttocks", 0.0005),), "imu_seat"),
])
def test_compiled_feedback_loop_equals_the_python_loop(monkeypatch, effects, mode):
    """The compiled sub-step loop (the library's laws as data) against the Python loop with the effects' own
    closures, on the same SYNTHETIC input: the same recursion, to rounding (1e-10 of the output range)."""
    from moto_vib_ros.dynamics import compiled, feedback_compiled

    if not compiled.numba_installed():
        pytest.skip("numba (the [fast] extra) is not installed")
    model = load_model().with_effects(*effects)
    rng = np.random.default_rng(9)
    t = np.arange(0.0, 30.0, 1 / 400)
    front = MultiSine.random(rng, f_lo=0.4, f_hi=18.0, n=60, rms_m=6e-3)
    u = np.column_stack([front(t), front(t - 0.15)]) if mode == "road" else 30.0 * np.gradient(
        np.gradient(front(t), t), t) / 40.0
    outs = ["acc.head", "seat_force"]
    used = []
    run = feedback_compiled.run_feedback

    def spy(*args):
        out = run(*args)
        used.append(out is not None)
        return out

    monkeypatch.setattr(feedback_compiled, "run_feedback", spy)
    fast = simulate_model(model, t, u, outs, realisation=mode)
    assert used and all(used), "the compiled loop did not run"
    monkeypatch.setattr(feedback_compiled, "available", lambda n: False)
    slow = simulate_model(model, t, u, outs, realisation=mode)
    for name in outs:
        scale = np.ptp(slow[name])
        assert scale > 0 and np.max(np.abs(fast[name] - slow[name])) <= 1e-10 * scale, name
    np.testing.assert_allclose(fast.final_state, slow.final_state, rtol=0,
                               atol=1e-10 * np.max(np.abs(slow.final_state)))


@pytest.mark.parametrize("laws", ["none", "one law and a node force", "two laws", "a law of time beside one"])
def test_the_test_plants_compiled_rk4_loop_is_its_python_loop(laws, monkeypatch):
    """SYNTHETIC: the test plant's RK4 compiled (support/rk4_loop.py) and in Python give the same motion."""
    import importlib.util

    import support.effect_plants as plants

    if importlib.util.find_spec("numba") is None:
        pytest.skip("the compiled loop needs numba (extra [fast])")
    ran, original = [], plants.compiled_rk4

    def spy(*args):
        out = original(*args)
        ran.append(out is not None)
        return out

    monkeypatch.setattr(plants, "compiled_rk4", spy)
    model = load_model()
    front = MultiSine.random(np.random.default_rng(4), f_lo=0.5, f_hi=20.0, n=30, rms_m=3e-3)
    rear = shifted(front, 0.14)
    t = np.arange(0.0, 1.5, 1.0 / PLANT_RATE_HZ)
    kw = {"none": {}, "one law and a node force": {
        "tensions": {"rear_suspension": lambda e, v: ((2000.0 if v < 0 else 7000.0) - 4000.0) * v},
        "node_forces": [("chassis", lambda x: 50.0 * np.sin(2 * np.pi * 9.1 * x))]}, "two laws": {
        "tensions": {"rear_suspension": lambda e, v: 80.0 * np.tanh(v / 0.002),
                     "buttocks": lambda e, v: 49340.0 * e**3 / 0.0003**2}}, "a law of time beside one": {
        "tensions": {"buttocks": lambda e, v: 49340.0 * e**3 / 0.0003**2},
        "timed_tensions": {"rear_suspension": lambda e, v, tt: ((2000.0 if v < 0 else 7000.0) * (1 - 0.3 * tt)
                                                                - 4000.0) * v}}}[laws]
    fast = rk4_plant(model, front, rear, t, **kw)
    slow = rk4_plant(model, front, rear, t, compiled=False, **kw)
    assert ran == [True]  # the compiled loop ran once (the Python loop never calls it)
    for key in ("seat", "head", "force"):
        scale = np.max(np.abs(slow[key]))
        assert scale > 0 and np.max(np.abs(fast[key] - slow[key])) <= 1e-10 * scale, key


def test_a_continued_integration_takes_the_inputs_before_it_one_per_drive_column():
    """``u_before`` (the drive one step before ``t[0]``) must hold every drive column: a front road alone with
    a rear from the model's input stage is refused in one line, naming the argument and what was expected."""
    from moto_vib_ros.errors import MotoVibError

    model = load_model().with_effects(AsymmetricDamping("rear_suspension", 2000.0, 7000.0))
    t = np.arange(0.0, 2.0, 1.0 / 1600.0)
    u = 0.01 * np.sin(2 * np.pi * 3.0 * t)
    with pytest.raises(MotoVibError, match=r"u_before: 1 values; expected 2, one per drive column"):
        simulate_model(model, t, u, u_before=np.array([0.0]))
    # at rest before t[0], the slope into it zero: the same as no u_before
    both = np.column_stack([u, u])
    np.testing.assert_array_equal(simulate_model(model, t, both, u_before=both[0]).y, simulate_model(model, t, both).y)
