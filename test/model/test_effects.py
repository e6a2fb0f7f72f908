"""The effect library as model data: YAML round trip, validation naming the field."""

from __future__ import annotations

import numpy as np
import pytest

from moto_vib_ros.model import ModelConfigError, load_model, model_from_dict, model_to_dict, save_model
from moto_vib_ros.model.effects import (
    AsymmetricDamping,
    AttachedMass,
    CoulombFriction,
    ElementChange,
    MassChange,
    MissingElement,
    ProgressiveStiffness,
    SensorLowpass,
    WheelbaseDelay,
)


def test_effects_round_trip_through_yaml(tmp_path):
    m = load_model().with_effects(WheelbaseDelay(0.19, 1.23), AsymmetricDamping("rear_suspension", 3000.0, 6000.0),
                                  ElementChange("seat_cushion", damping_factor=1.5), MassChange("head", 1.3),
                                  MissingElement(("chassis", "road_front"), stiffness=5000.0),
                                  AttachedMass("chassis", 12.0, 9.2, 0.06), CoulombFriction("neck", 5.0, 0.004),
                                  SensorLowpass("/imu/head", 21.0, 4, "bessel"))
    back = load_model(save_model(m, tmp_path / "m.yaml"))
    assert back.effects == m.effects


def test_structural_effects_change_the_netlist_every_command_uses():
    """The linear stage: the matrices are the paper's with the element, mass and new element changed."""
    from moto_vib_ros.model import assemble

    base = load_model()
    m = base.with_effects(ElementChange("seat_cushion", 0.5, 2.0), MassChange("chassis", 1.2),
                          MissingElement(("front_wheel", "chassis"), 30000.0, 800.0))
    a, b = assemble(base), assemble(m)
    i, j, s = (base.node_index(n) for n in ("front_wheel", "chassis", "seat"))
    assert b.M[j, j] == pytest.approx(69.0 * 1.2)
    assert b.K[s, s] - a.K[s, s] == pytest.approx(-0.5 * 19600.0)  # the cushion is the seat node's lower spring
    assert b.C[j, s] - a.C[j, s] == pytest.approx(-1.0 * 1500.0)  # coupling -c: c doubled
    assert b.K[i, j] - a.K[i, j] == pytest.approx(-30000.0) and b.C[i, i] - a.C[i, i] == pytest.approx(800.0)


def test_an_attached_mass_is_the_independent_plants_added_node():
    """A 12 kg top box on the chassis (40 kN/m, 80 N s/m as mass, frequency and damping ratio): the road ->
    seat and head accelerance equal those of test/support/plants.py's netlist with the node added (its own M, C, K),
    within 1e-9 relative over 0.5-20 Hz; and the host feels den Hartog's dynamic mass m (cs + k)/(ms^2 + cs + k)."""
    import math
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from moto_vib_ros.dynamics.statespace import mode_state_space
    from moto_vib_ros.model.realisation import linear_part

    from support.plants import Plant

    m, k, c = 12.0, 40000.0, 80.0
    wn = math.sqrt(k / m)
    eff = AttachedMass("chassis", m, wn / (2 * math.pi), c / (2 * math.sqrt(k * m)))
    assert eff.stiffness == pytest.approx(k, rel=1e-12) and eff.damping == pytest.approx(c, rel=1e-12)
    lin = linear_part(load_model().with_effects(eff))
    f = np.linspace(0.5, 20.0, 40)
    ss = mode_state_space(lin, "road").select_outputs(["acc.seat", "acc.head", "acc.chassis",
                                                       "acc.body_on_chassis"])
    H = ss.frequency_response(f)  # (F, outputs, inputs)
    plant = Plant.paper().node_added("box", m, "chassis", k, c)
    M, C, K, Bk, Bc = plant.matrices()
    for i, fi in enumerate(f):
        s = 2j * np.pi * fi
        z = np.linalg.solve(-(2 * np.pi * fi) ** 2 * M + s * C + K, Bk + s * Bc)  # displacement per road input
        acc = s**2 * z
        for row, node in enumerate(("seat", "head", "chassis")):
            np.testing.assert_allclose(H[i, row], acc[plant.idx(node)], rtol=1e-9)
        # the box's force on the chassis over the chassis' acceleration: den Hartog's dynamic mass (the rear
        # road: in the paper's netlist the front road reaches the handlebar, not the chassis)
        dyn = H[i, 3, 1] * m / H[i, 2, 1]
        np.testing.assert_allclose(dyn, m * (c * s + k) / (m * s**2 + c * s + k), rtol=1e-9)


@pytest.mark.parametrize("effect,message", [
    ({"effect": "tyre_wear"}, "expected one of wheelbase_delay"),
    ({"effect": "coulomb_friction", "element": "swingarm", "force_n": 10}, "effects[0].element"),
    ({"effect": "progressive_stiffness", "element": "neck", "d0_m": -0.01}, "a reference deflection > 0 m"),
    ({"effect": "engine_harmonic", "node": "chassis", "freq_hz": 12.0}, "effects[0].force_n' is missing"),
    ({"effect": "sensor_time_offset", "topic": "imu/seat", "offset_s": 0.01}, "starting with '/'"),
    ({"effect": "element_change", "element": "neck"}, "sets neither stiffness_factor nor damping_factor"),
    ({"effect": "element_change", "element": "neck", "damping_factor": 0.0}, "a damping factor > 0"),
    ({"effect": "mass_change", "node": "head", "factor": 1e-300}, "a mass factor > 0"),
    ({"effect": "missing_element", "between": ["seat", "chassis"], "stiffness": 1.0}, "already joined"),
    ({"effect": "missing_element", "between": ["road_front", "chassis"], "stiffness": 1.0}, "[node, node or road"),
    ({"effect": "missing_element", "between": ["head", "chassis"]}, "sets neither stiffness nor damping"),
    ({"effect": "missing_element", "between": ["head", "chassis"], "stiffness": 1e300}, "a stiffness >= 0 N/m"),
    ({"effect": "attached_mass", "node": "boot", "mass_kg": 5, "frequency_hz": 8, "damping_ratio": 0.1},
     "effects[0].node"),
    ({"effect": "attached_mass", "node": "chassis", "mass_kg": 5, "frequency_hz": 0, "damping_ratio": 0.1},
     "a mount frequency > 0 Hz"),
    ({"effect": "coulomb_friction", "element": "neck", "force_n": 5, "transition_m_s": -1},
     "a transition velocity > 0 m/s"),
    ({"effect": "sensor_lowpass", "topic": "/imu/head", "cutoff_hz": 0.0}, "a -3 dB cutoff > 0"),
    ({"effect": "sensor_lowpass", "topic": "/imu/head", "cutoff_hz": 20.0, "order": 2.5}, "effects[0].order"),
    ({"effect": "sensor_lowpass", "topic": "/imu/head", "cutoff_hz": 20.0, "order": 9}, "an integer from 1 to 8"),
    ({"effect": "sensor_lowpass", "topic": "/imu/head", "cutoff_hz": 20.0, "kind": "fir"},
     "expected one of butterworth, bessel"),
])
def test_bad_effects_name_the_field(effect, message):
    data = model_to_dict(load_model())
    data["effects"] = [effect]
    with pytest.raises(ModelConfigError, match=message.replace("[", r"\[").replace("]", r"\]")):
        model_from_dict(data, "bad.yaml")


@pytest.mark.parametrize("effect", [
    AsymmetricDamping("buttocks", 3000.0, 1500.0),
    ProgressiveStiffness("buttocks", 4e-3),
    CoulombFriction("buttocks", 40.0),
])
def test_frequency_domain_linearisation_is_the_describing_function(effect):
    """The equivalent k or c a frequency response uses = the first Fourier coefficient of the element's
    force over one cycle of the reference motion (X = 5 mm, or V = 0.1 m/s), by quadrature."""
    from moto_vib_ros.model.effects.base import REFERENCE_DEFLECTION_M, REFERENCE_VELOCITY_M_S
    from moto_vib_ros.model.realisation import equivalent_linear

    model = load_model()
    el = model.element("buttocks")
    lin = equivalent_linear(model.with_effects(effect))
    assert len(lin.notes) == 1 and effect.name in lin.notes[0]
    theta = np.linspace(0.0, 2 * np.pi, 20000, endpoint=False)
    if isinstance(effect, ProgressiveStiffness):
        e = REFERENCE_DEFLECTION_M * np.sin(theta)
        force = el.stiffness * e * (1 + (e / effect.d0_m) ** 2)  # the law as documented, not the code's closure
        k_eq = 2 * np.mean(force * np.sin(theta)) / REFERENCE_DEFLECTION_M
        assert lin.model.element("buttocks").stiffness == pytest.approx(k_eq, rel=1e-9)
        return
    v = REFERENCE_VELOCITY_M_S * np.cos(theta)
    if isinstance(effect, AsymmetricDamping):
        force = np.where(v < 0, effect.c_compression, effect.c_rebound) * v
    else:
        force = el.damping * v + effect.force_n * np.sign(v)
    c_eq = 2 * np.mean(force * np.cos(theta)) / REFERENCE_VELOCITY_M_S
    assert lin.model.element("buttocks").damping == pytest.approx(c_eq, rel=1e-6)


def test_a_clock_rate_corrects_the_stamps_its_clock_gave():
    """stamp = true + offset + rate (true - since): true_times inverts stamps_of to rounding, and a live
    pipeline's correction (the same formula on one stamp) agrees."""
    from moto_vib_ros.model.effects import SensorClockRate
    from moto_vib_ros.model.realisation import InputTransform

    since = 1.75e9 + 30.0
    model = load_model().with_effects(SensorClockRate("/imu/head", 0.004, 250.0, since))
    inputs = InputTransform(model)
    true = 1.75e9 + np.linspace(0.0, 3600.0, 1001)
    stamps = inputs.stamps_of("/imu/head", true)
    # as the clock ran (a stamp of 1.75e9 s holds 0.24 us)
    assert np.allclose(stamps - true, 0.004 + 250e-6 * (true - since), rtol=0, atol=1e-6)
    assert np.max(np.abs(inputs.true_times("/imu/head", stamps) - true)) < 1e-6
    assert np.array_equal(inputs.true_times("/imu/seat", stamps), stamps)  # another stream's clock is true
    assert inputs.drifts(["/imu/head", "/imu/seat"]) == {"/imu/head": (250e-6, since)}
