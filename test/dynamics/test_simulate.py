"""Time-domain engines against independent references: the FRF (steady-state sines), scipy.signal.lsim
(random input), a fine uniform grid (irregular dt), and the full model (IMU-driven rider chain)."""

# Over 400 lines: each engine against the same independent references (FRF, lsim, a fine grid).
from __future__ import annotations

import importlib.util
import subprocess
import sys

import numpy as np
import pytest
from scipy import signal

from moto_vib_ros.dynamics.frequency import node_displacement_frf, seat_to_head_transmissibility
from moto_vib_ros.dynamics.simulate import StreamingSimulator, simulate
from moto_vib_ros.dynamics.statespace import prescribed_motion_state_space
from moto_vib_ros.model.realisation import linear_part


def _lsim_outputs(ss, t, u, x0):
    _, y, _ = signal.lsim((ss.A, ss.B, ss.C, ss.D), u, t, X0=x0)
    du = np.vstack([np.zeros((1, u.shape[1])), np.diff(u, axis=0)]) / (t[1] - t[0])
    return y + du @ ss.E.T


def _amp_phase(t, y, f):
    """Least-squares amplitude and phase of the f-component: y ~ a sin(wt) + b cos(wt) + c."""
    w = 2 * np.pi * f
    X = np.column_stack([np.sin(w * t), np.cos(w * t), np.ones_like(t)])
    a, b, _ = np.linalg.lstsq(X, y, rcond=None)[0]
    return complex(a, b)  # phasor relative to sin(wt): a + j b  (y = Im[(a + jb) e^{jwt}])


@pytest.mark.parametrize("f", [0.7, 2.0, 3.98, 7.24, 12.0, 19.0])
def test_steady_state_sine_matches_frf(paper_model, road_ss, f):
    fs = 1000.0
    A = 0.015  # the paper's 15 mm rig amplitude
    n_settle = int(np.ceil(6.0 * f)) / f  # >= 6 s of settling, whole periods
    t = np.arange(0, n_settle + 10 / f * max(1, int(f)), 1 / fs)
    u = A * np.sin(2 * np.pi * f * t)
    res = simulate(road_ss, t, np.column_stack([u, u]), outputs=["acc.seat", "acc.head", "seat_force"], x0="zero")
    tail = t >= n_settle
    Z = node_displacement_frf(paper_model, [f])[0]
    w = 2 * np.pi * f
    idx = [paper_model.node_index(r) for r in paper_model.rider]
    expected = {
        "acc.seat": -(w**2) * A * Z[paper_model.node_index("seat")],
        "acc.head": -(w**2) * A * Z[paper_model.node_index("head")],
        "seat_force": -(w**2) * A * (Z[idx] @ paper_model.masses[idx]),
    }
    for name, ph in expected.items():
        got = _amp_phase(t[tail], res[name][tail], f)
        assert abs(got) == pytest.approx(abs(ph), rel=0.005), name
        assert np.degrees(np.angle(got / ph)) == pytest.approx(0.0, abs=0.5), name


ENGINES = ["lfilter", pytest.param("compiled", marks=pytest.mark.skipif(
    importlib.util.find_spec("numba") is None, reason="the compiled engine needs numba (extra [fast])"))]


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize(("fs", "seed"), [(1000.0, 1), (237.0, 2)])
def test_batch_and_streaming_equal_lsim(road_ss, fs, seed, engine):
    rng = np.random.default_rng(seed)
    n = 6000
    t = np.arange(n) / fs
    u = np.cumsum(rng.standard_normal((n, 2)), axis=0) * 1e-4 + rng.standard_normal((n, 2)) * 1e-5
    x0 = rng.standard_normal(road_ss.n_states) * 1e-3
    ref = _lsim_outputs(road_ss, t, u, x0)
    scale = np.max(np.abs(ref), axis=0)
    batch = simulate(road_ss, t, u, x0=x0, engine=engine)
    assert np.max(np.abs(batch.y - ref) / scale) < 1e-9
    st = StreamingSimulator(road_ss)
    y = [st.reset(t[0], u[0], x0)] + [st.step(t[k], u[k]) for k in range(1, n)]
    assert np.max(np.abs(np.array(y)[1:] - ref[1:]) / scale) < 1e-9  # sample 0 has no input slope yet
    _, _, x_ref = signal.lsim((road_ss.A, road_ss.B, road_ss.C, road_ss.D), u, t, X0=x0)
    np.testing.assert_allclose(batch.final_state, x_ref[-1], rtol=1e-9, atol=1e-12 * np.abs(x_ref).max())


@pytest.mark.skipif(importlib.util.find_spec("numba") is None, reason="the compiled engine needs numba (extra [fast])")
@pytest.mark.parametrize("drive", ["road", "seat IMU", "axle IMUs"])
def test_compiled_engine_on_two_threads_equals_lsim(paper_model, road_ss, drive, monkeypatch, tmp_path):
    """The compiled engine splits the modes over two threads from TWO_THREADS_FROM on (lowered here so a
    short recording takes that path); the outputs and final state equal lsim's on three realisations
    (pairs and real modes, one and two inputs)."""
    from moto_vib_ros.dynamics import compiled

    monkeypatch.setattr(compiled, "TWO_THREADS_FROM", 1000)
    monkeypatch.setattr(compiled, "_threads", lambda: 2)
    monkeypatch.setenv("MOTO_VIB_KERNEL_CACHE", str(tmp_path))
    shares = []
    call = compiled._call
    monkeypatch.setattr(compiled, "_call", lambda job, u: (shares.append(job[1].shape[0] + job[2].shape[0]),
                                                           call(job, u)))
    ss = {"road": road_ss, "seat IMU": prescribed_motion_state_space(paper_model, ["seat"]),
          "axle IMUs": prescribed_motion_state_space(paper_model, ["front_wheel", "rear_wheel"])}[drive]
    ss = ss.select_outputs(["acc.head", "seat_force"] + (["acc.seat"] if drive != "seat IMU" else []))
    rng = np.random.default_rng(11)
    t = np.arange(5003) / 400.0
    u = signal.lfilter([1.0], [1.0, -0.95], rng.standard_normal((t.size, ss.n_inputs)), axis=0) * 1e-3
    x0 = rng.standard_normal(ss.n_states) * 1e-4
    ref = _lsim_outputs(ss, t, u, x0)
    got = simulate(ss, t, u, x0=x0, engine="compiled")
    assert np.max(np.abs(got.y - ref) / np.abs(ref).max(axis=0)) < 1e-9
    _, _, x_ref = signal.lsim((ss.A, ss.B, ss.C, ss.D), u, t, X0=x0)
    np.testing.assert_allclose(got.final_state, x_ref[-1], rtol=1e-9, atol=1e-12 * np.abs(x_ref).max())
    assert len(shares) == 2 and min(shares) > 0 and sum(shares) == np.sum(np.linalg.eigvals(ss.A).imag >= 0)


@pytest.mark.skipif(importlib.util.find_spec("numba") is None, reason="the compiled engine needs numba (extra [fast])")
def test_the_generic_kernel_runs_short_recordings_and_a_shape_kernel_long_ones(road_ss, monkeypatch, tmp_path):
    """Below SPECIALISE_FROM samples the generic kernel (compiled once for every shape) runs; from it the
    shape's own kernel, which is then marked compiled and taken for short recordings of that shape too. Both
    equal lsim to 1e-9 and each other to 1e-13 (the same sums, in the same order)."""
    from moto_vib_ros.dynamics import compiled

    monkeypatch.setenv("MOTO_VIB_KERNEL_CACHE", str(tmp_path))
    monkeypatch.setattr(compiled, "_kernels", {})
    used = []
    call = compiled._call
    monkeypatch.setattr(compiled, "_call", lambda job, u: (used.append(job[0] is compiled.generic_kernel()),
                                                           call(job, u)))
    ss = road_ss.select_outputs(["acc.head", "seat_force"])
    rng = np.random.default_rng(5)
    t = np.arange(6000) / 400.0
    u = signal.lfilter([1.0], [1.0, -0.95], rng.standard_normal((t.size, 2)), axis=0) * 1e-3
    ref = _lsim_outputs(ss, t, u, np.zeros(ss.n_states))
    scale = np.abs(ref).max(axis=0)
    generic = simulate(ss, t, u, x0="zero", engine="compiled").y
    monkeypatch.setattr(compiled, "SPECIALISE_FROM", 5000)
    shaped = simulate(ss, t, u, x0="zero", engine="compiled").y
    monkeypatch.setattr(compiled, "SPECIALISE_FROM", 200_000)
    monkeypatch.setattr(compiled, "_kernels", {})  # a new process: the mark in the cache says it is compiled
    again = simulate(ss, t[:3000], u[:3000], x0="zero", engine="compiled").y
    assert used == [True, False, False]
    assert np.max(np.abs(generic - ref) / scale) < 1e-9 and np.max(np.abs(shaped - generic) / scale) < 1e-13
    np.testing.assert_array_equal(again, shaped[:3000])
    assert len(list(tmp_path.glob("modal_kernel_*.compiled"))) == 1


@pytest.mark.skipif(importlib.util.find_spec("numba") is None, reason="the compiled engine needs numba (extra [fast])")
def test_compiled_kernel_loads_from_its_cache_in_a_new_process(tmp_path):
    """A kernel compiled by one process is loaded by the next from the cache directory (numba finds
    the generated module by name), and gives the same numbers."""
    code = ("import numpy as np; from moto_vib_ros.dynamics import compiled as c; k = c.kernel(1, 1, 1, 1); "
            "y = np.empty((3, 1)); q = np.zeros((1, 2)); rq = np.zeros(1); "
            "k(np.array([[0.5, 0.5, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0]]), np.array([[0.25, 0.0, 1.0, 1.0]]), "
            "np.zeros((1, 1)), np.zeros((1, 1)), q, rq, np.ones((3, 1)), y); print(y.ravel().tolist())")
    env = {**__import__("os").environ, "MOTO_VIB_KERNEL_CACHE": str(tmp_path)}
    runs = [subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120,
                           check=False)
            for _ in range(2)]
    for run in runs:
        assert run.returncode == 0, run.stderr
    # by hand (u = 1, pair lam 0.5+0.5j with P1 = 1 and c = 1; real lam 0.25 with P1 = 1 and c = 1):
    # q1 = 1, r1 = 1, y1 = 2; q2 = 0.5+0.5j + 1, r2 = 0.25 + 1, y2 = Re(q2) + r2 = 2.75
    assert [float(v) for v in runs[0].stdout.strip()[1:-1].split(",")] == [0.0, 2.0, 2.75]
    assert runs[1].stdout == runs[0].stdout
    assert list(tmp_path.glob("__pycache__/*.nbi")), "numba wrote no cache index"


@pytest.mark.skipif(importlib.util.find_spec("numba") is None, reason="the compiled engine needs numba (extra [fast])")
def test_compiled_engine_without_a_writable_cache_falls_back_to_lfilter(road_ss, monkeypatch):
    """No directory for the kernels: 'auto' warns and runs lfilter (equal to lsim), 'compiled' says why."""
    from moto_vib_ros.dynamics import compiled

    def unwritable(name, src):
        raise OSError("no writable directory for the compiled kernels (set MOTO_VIB_KERNEL_CACHE)")

    monkeypatch.setattr(compiled, "_write_source", unwritable)
    monkeypatch.setattr(compiled, "_kernels", {})
    rng = np.random.default_rng(3)
    t = np.arange(12_000) / 400.0
    u = np.cumsum(rng.standard_normal((t.size, 2)), axis=0) * 1e-4
    ref = _lsim_outputs(road_ss.select_outputs(["acc.head", "acc.seat"]), t, u, np.zeros(road_ss.n_states))
    with pytest.warns(RuntimeWarning, match="compiled engine unavailable"):
        got = simulate(road_ss, t, u, outputs=["acc.head", "acc.seat"], x0="zero")
    assert np.max(np.abs(got.y - ref) / np.abs(ref).max(axis=0)) < 1e-9
    with pytest.raises(OSError, match="MOTO_VIB_KERNEL_CACHE"):
        simulate(road_ss, t, u, outputs=["acc.head"], x0="zero", engine="compiled")


@pytest.mark.skipif(importlib.util.find_spec("numba") is None, reason="the compiled engine needs numba (extra [fast])")
def test_two_thread_engine_works_in_a_forked_child(road_ss, monkeypatch):
    """A process forked after the two-thread path ran (its pool's thread is not inherited) still finishes."""
    import multiprocessing as mp

    from moto_vib_ros.dynamics import compiled

    monkeypatch.setattr(compiled, "TWO_THREADS_FROM", 1000)
    rng = np.random.default_rng(4)
    t = np.arange(12_000) / 400.0
    u = np.cumsum(rng.standard_normal((t.size, 2)), axis=0) * 1e-4
    parent = simulate(road_ss, t, u, outputs=["acc.seat"], x0="zero", engine="compiled").y
    ctx = mp.get_context("fork")
    with ctx.Pool(1) as pool:
        child = pool.apply_async(_simulate_in_child, (road_ss, t, u)).get(timeout=120)
    np.testing.assert_array_equal(child, parent)


def _simulate_in_child(ss, t, u):
    from moto_vib_ros.dynamics import compiled

    compiled.TWO_THREADS_FROM = 1000
    return simulate(ss, t, u, outputs=["acc.seat"], x0="zero", engine="compiled").y


def test_batch_long_recording_crosses_chunks(road_ss):
    """Longer than the engine's internal chunk: the chunk seams must be invisible."""
    rng = np.random.default_rng(7)
    n = 70_001
    t = np.arange(n) / 500.0
    u = signal.lfilter([1.0], [1.0, -0.99], rng.standard_normal((n, 2)), axis=0) * 1e-4
    ref = _lsim_outputs(road_ss.select_outputs(["acc.head", "disp.chassis"]), t, u, np.zeros(road_ss.n_states))
    got = simulate(road_ss, t, u, outputs=["acc.head", "disp.chassis"], x0="zero").y
    assert np.max(np.abs(got - ref) / np.abs(ref).max(axis=0)) < 1e-9


def test_irregular_dt_equals_fine_uniform_grid(road_ss):
    """Irregular stamps on a 0.1 ms lattice: the exact FOH steps equal lsim on the 0.1 ms grid of the
    same piecewise-linear input."""
    rng = np.random.default_rng(3)
    steps = rng.integers(5, 40, size=800) * 1e-4  # 0.5-4 ms jittered stamps
    t_irr = np.concatenate([[0.0], np.cumsum(steps)])
    u_irr = np.cumsum(rng.standard_normal((t_irr.size, 2)), axis=0) * 2e-4
    fine = np.round(t_irr / 1e-4).astype(int)
    t_fine = np.arange(fine[-1] + 1) * 1e-4
    u_fine = np.column_stack([np.interp(t_fine, t_irr, u_irr[:, j]) for j in range(2)])
    sel = road_ss.select_outputs(["acc.seat", "acc.head", "vel.chassis"])
    ref = _lsim_outputs(sel, t_fine, u_fine, np.zeros(road_ss.n_states))
    # The FOH slope term of acc outputs uses each irregular interval; compare the state-driven part
    # on outputs without feedthrough (seat/head/chassis have none).
    res = simulate(road_ss, t_irr, u_irr, outputs=["acc.seat", "acc.head", "vel.chassis"], x0="zero")
    assert np.max(np.abs(res.y - ref[fine]) / np.abs(ref).max(axis=0)) < 1e-9


def _van_loan_steps(ss, t, u):
    """Outputs and final state from rest, Van Loan's expm FOH discretisation computed afresh per step."""
    from moto_vib_ros.dynamics.statespace import discretize_foh

    x = ss.rest_state(u[0])
    ref = [ss.C @ x + ss.D @ u[0]]
    for k in range(1, t.size):
        h = t[k] - t[k - 1]
        d = discretize_foh(ss, h)
        x = d.Ad @ x + d.B0 @ u[k - 1] + d.B1 @ u[k]
        ref.append(ss.C @ x + ss.D @ u[k] + ss.E @ (u[k] - u[k - 1]) / h)
    return np.array(ref), x


STEPPERS = [pytest.param(False, id="numpy"), pytest.param(True, id="compiled", marks=pytest.mark.skipif(
    importlib.util.find_spec("numba") is None, reason="the compiled step loop needs numba (extra [fast])"))]


@pytest.mark.parametrize("compiled", STEPPERS)
def test_streaming_wall_clock_jitter_equals_block_exponential_steps(road_ss, compiled):
    """Stamps jittered continuously (every dt new, as wall-clock stamps are), then a regular stretch: the
    streaming steps (mode by mode while stamps jitter, in numpy or the compiled loop; the cached W once one
    dt recurs alone) equal Van Loan's expm discretisation computed afresh for every step."""
    rng = np.random.default_rng(11)
    sel = road_ss.select_outputs(["acc.seat", "acc.head", "seat_force"])
    dt = np.concatenate([1e-3 + 3e-4 * rng.uniform(-1, 1, 400), np.full(1500, 2.5e-3)])
    t = 5.0 + np.concatenate([[0.0], np.cumsum(dt)])
    u = np.cumsum(rng.standard_normal((t.size, 2)), axis=0) * 1e-4
    st = StreamingSimulator(sel, compiled=compiled)
    assert (st._kernel is not None) == compiled  # white box: the path asked for is the one that ran
    y = np.array([st.reset(t[0], u[0])] + [st.step(t[k], u[k]) for k in range(1, t.size)])
    ref, x = _van_loan_steps(sel, t, u)
    assert np.max(np.abs(y - ref) / np.abs(ref).max(axis=0)) < 1e-10
    assert len(st._cache) >= 1  # white box: the regular stretch did reach the cached-W path
    np.testing.assert_allclose(st.state, x, rtol=1e-9, atol=1e-12 * np.abs(x).max())


@pytest.mark.parametrize("compiled", STEPPERS)
@pytest.mark.parametrize("mode", ["road", "imu_seat", "imu_axles"])
def test_block_steps_equal_block_exponential_steps(paper_model, mode, compiled):
    """step_block over blocks of 1-300 wall-clock-jittered samples (5 kHz, the node's block path) equals
    Van Loan's expm discretisation computed afresh for every step, outputs and final state."""
    from moto_vib_ros.dynamics.statespace import mode_state_space

    ss = mode_state_space(paper_model, mode)
    rng = np.random.default_rng(17)
    t = 3.0 + np.cumsum(2e-4 * rng.uniform(0.7, 1.3, 1500))
    u = np.cumsum(rng.standard_normal((t.size, ss.n_inputs)), axis=0) * 1e-4
    st = StreamingSimulator(ss, compiled=compiled)
    ys, k = [st.reset(t[0], u[0])[None, :]], 1
    while k < t.size:
        n = int(rng.integers(1, 300))
        ys.append(st.step_block(t[k : k + n], u[k : k + n]))
        k += n
    y = np.vstack(ys)
    ref, x = _van_loan_steps(ss, t, u)
    scale = np.maximum(np.abs(ref).max(axis=0), 1e-300)
    assert np.max(np.abs(y - ref) / scale) < 1e-10
    np.testing.assert_allclose(st.state, x, rtol=0, atol=1e-10 * np.abs(x).max())


@pytest.mark.parametrize("compiled", STEPPERS)
def test_block_steps_on_a_lattice_equal_lsim_on_the_fine_grid(road_ss, compiled):
    """Irregular stamps on a 0.1 ms lattice stepped in blocks equal lsim on the 0.1 ms grid (an
    integrator the package does not share) of the same piecewise-linear input."""
    rng = np.random.default_rng(5)
    t_irr = np.concatenate([[0.0], np.cumsum(rng.integers(1, 12, size=3000) * 1e-4)])
    u_irr = np.cumsum(rng.standard_normal((t_irr.size, 2)), axis=0) * 2e-4
    fine = np.round(t_irr / 1e-4).astype(int)
    t_fine = np.arange(fine[-1] + 1) * 1e-4
    u_fine = np.column_stack([np.interp(t_fine, t_irr, u_irr[:, j]) for j in range(2)])
    outs = ["acc.seat", "acc.head", "vel.chassis"]  # no feedthrough: the slope term is the interval's
    ref = _lsim_outputs(road_ss.select_outputs(outs), t_fine, u_fine, np.zeros(road_ss.n_states))[fine]
    st = StreamingSimulator(road_ss, outputs=outs, compiled=compiled)
    st.reset(t_irr[0], u_irr[0], x0="zero")
    y = np.vstack([st.step_block(t_irr[k : k + 64], u_irr[k : k + 64]) for k in range(1, t_irr.size, 64)])
    assert np.max(np.abs(y - ref[1:]) / np.abs(ref).max(axis=0)) < 1e-9


def test_block_step_refuses_stamps_that_do_not_increase(road_ss):
    st = StreamingSimulator(road_ss)
    with pytest.raises(ValueError, match="started simulator"):
        st.step_block(np.array([0.1, 0.2]), np.zeros((2, 2)))
    st.reset(0.0, [0.0, 0.0])
    with pytest.raises(ValueError, match="increasing"):
        st.step_block(np.array([0.1, 0.1]), np.zeros((2, 2)))


def test_rest_state_is_static(road_ss):
    t = np.arange(2000) / 1000.0
    u = np.full((t.size, 2), 0.02)  # the bike parked on a 20 mm plate
    res = simulate(road_ss, t, u)
    assert np.max(np.abs(res["acc.head"])) < 1e-9
    np.testing.assert_allclose(res["disp.head"], 0.02, rtol=1e-9)


def test_seat_force_equals_buttocks_element_force(paper_model, road_ss):
    """Eq. 14 (sum m_k a_k over the rider) equals the force k6 (z5 - z6) + c6 (v5 - v6) in element 6."""
    rng = np.random.default_rng(11)
    t = np.arange(5000) / 1000.0
    u = signal.lfilter([1.0], [1.0, -0.98], rng.standard_normal((t.size, 2)), axis=0) * 1e-3
    names = ["seat_force", "disp.seat", "disp.lower_torso", "vel.seat", "vel.lower_torso"]
    res = simulate(road_ss, t, u, outputs=names)
    el = paper_model.element("buttocks")
    force = el.stiffness * (res["disp.seat"] - res["disp.lower_torso"]) + el.damping * (
        res["vel.seat"] - res["vel.lower_torso"])
    np.testing.assert_allclose(res["seat_force"], force, atol=1e-9 * np.abs(force).max())


def test_prescribed_seat_frf_equals_sth(paper_model):
    f = np.geomspace(0.1, 20, 200)
    ss = prescribed_motion_state_space(paper_model, ["seat"])
    H = ss.frequency_response(f)
    i_head, i_seat = ss.output_names.index("acc.head"), ss.output_names.index("acc.seat")
    np.testing.assert_allclose(H[:, i_head, 0] / H[:, i_seat, 0],
                               seat_to_head_transmissibility(paper_model, f).value, rtol=1e-9)


def test_imu_driven_rider_chain_matches_full_model(paper_model, road_ss):
    """Seat acceleration from the full model, fed to the IMU-driven rider chain, gives the same head
    acceleration and seat force (the two differ only by FOH of a different input signal)."""
    rng = np.random.default_rng(5)
    fs = 2000.0
    t = np.arange(int(20 * fs)) / fs
    b, a = signal.butter(4, 25.0, fs=fs)
    road = signal.filtfilt(b, a, np.cumsum(rng.standard_normal(t.size)) * 2e-4)
    full = simulate(road_ss, t, np.column_stack([road, road]), outputs=["acc.seat", "acc.head", "seat_force"])
    imu = prescribed_motion_state_space(paper_model, ["seat"])
    drive = simulate(imu, t, full["acc.seat"], outputs=["acc.head", "seat_force"], x0="zero")
    keep = t > 2.0  # past the start-up transient of the zero initial state
    for name in ("acc.head", "seat_force"):
        err = np.sqrt(np.mean((drive[name][keep] - full[name][keep]) ** 2)) / np.sqrt(np.mean(full[name][keep] ** 2))
        assert err < 2e-3, name


def _pad_force(model, plant: dict[str, np.ndarray]) -> np.ndarray:
    """What a pad under the buttocks measures: the buttocks element's force, from the plant's seat and lower torso."""
    but = model.element("buttocks")
    return but.stiffness * (plant["disp.seat"] - plant["disp.lower_torso"]) + but.damping * (
        plant["vel.seat"] - plant["vel.lower_torso"])


@pytest.mark.parametrize("lower", ["chassis", "handlebar"])
def test_a_rider_joined_across_the_seat_is_driven_by_both_ends(paper_model, lower):
    """A backrest (chassis) or the arms (handlebar) joined to the upper torso: the imu_seat realisation takes
    the seat's acceleration and that node's acceleration, velocity and displacement relative to the seat, and
    matches an independent plant (exact steady state of an analytic multi-sine road, plants.py): head
    acceleration, and the seat pad's force as the buttocks element carries it (the rider's inertia, eq. 14,
    less what the new element takes)."""
    from moto_vib_ros.dynamics.nonlinear import simulate_model
    from moto_vib_ros.dynamics.statespace import driving_nodes, mode_state_space, rider_chain
    from moto_vib_ros.model.effects import MissingElement

    from support.plants import MultiSine, steady_state_road_plant

    model = paper_model.with_effects(MissingElement((lower, "upper_torso"), 8000.0, 300.0))
    lin = linear_part(model)
    assert driving_nodes(lin, "imu_seat") == ("seat", lower)
    assert rider_chain(lin) == ("lower_torso", "viscera", "upper_torso", "head")
    assert mode_state_space(lin, "imu_seat").input_names == ("acc.seat", f"acc.{lower}", f"relvel.{lower}",
                                                              f"reldisp.{lower}")
    rng = np.random.default_rng(31)
    fs = 1000.0
    t = np.arange(int(20 * fs)) / fs
    plant = steady_state_road_plant(lin, [MultiSine.random(rng), MultiSine.random(rng)], t)
    but = paper_model.element("buttocks")
    pad = _pad_force(paper_model, plant)
    u = np.column_stack([plant["acc.seat"], plant[f"acc.{lower}"], plant[f"vel.{lower}"] - plant["vel.seat"],
                         plant[f"disp.{lower}"] - plant["disp.seat"]])
    got = simulate_model(model, t, u, ["acc.head", "seat_force", "rel_disp.upper_torso", f"rel_vel.{lower}"],
                         realisation="imu_seat", x0="zero")
    keep = t > 5.0  # past the start-up transient of the zero initial state

    def rel(a: np.ndarray, b: np.ndarray) -> float:
        return float(np.sqrt(np.mean((a[keep] - b[keep]) ** 2) / np.mean(b[keep] ** 2)))

    assert rel(got["acc.head"], plant["acc.head"]) < 2e-3
    assert rel(got["seat_force"], pad) < 2e-3
    # motion relative to the seat, what element laws on this path are integrated on
    assert rel(got["rel_disp.upper_torso"], plant["disp.upper_torso"] - plant["disp.seat"]) < 2e-3
    assert rel(got[f"rel_vel.{lower}"], plant[f"vel.{lower}"] - plant["vel.seat"]) < 1e-12
    rider_inertia = sum(lin.masses[lin.node_index(r)] * plant[f"acc.{r}"] for r in lin.rider)
    assert rel(rider_inertia, pad) > 0.05  # the backrest's share is not small: eq. 14 alone would be wrong
    H = mode_state_space(lin, "road").frequency_response(np.array([2.0, 6.0]))
    names = mode_state_space(lin, "road").output_names
    pad_h = but.stiffness * (H[:, names.index("disp.seat")] - H[:, names.index("disp.lower_torso")]) + (
        but.damping * (H[:, names.index("vel.seat")] - H[:, names.index("vel.lower_torso")]))
    np.testing.assert_allclose(H[:, names.index("seat_force")], pad_h, rtol=1e-9)  # the full model's row too


def test_a_body_carried_by_the_rider_is_in_the_rider_chain_and_on_the_pad(paper_model):
    """A backpack (attached_mass on the upper torso): the imu_seat realisation integrates it with the rider,
    and its head acceleration and pad force (eq. 14 over the rider with the backpack) match the buttocks
    element's force and the head of the full road model's exact steady state (plants.py), within 2e-3."""
    from moto_vib_ros.dynamics.nonlinear import simulate_model
    from moto_vib_ros.dynamics.statespace import driving_nodes, rider_chain
    from moto_vib_ros.model.effects import AttachedMass

    from support.plants import MultiSine, steady_state_road_plant

    model = paper_model.with_effects(AttachedMass("upper_torso", 5.0, 6.4, 0.37))
    lin = linear_part(model)
    assert driving_nodes(lin, "imu_seat") == ("seat",)
    assert rider_chain(lin) == ("lower_torso", "viscera", "upper_torso", "head", "body_on_upper_torso")
    rng = np.random.default_rng(32)
    fs = 1000.0
    t = np.arange(int(20 * fs)) / fs
    plant = steady_state_road_plant(lin, [MultiSine.random(rng), MultiSine.random(rng)], t)
    pad = _pad_force(paper_model, plant)
    got = simulate_model(model, t, plant["acc.seat"], ["acc.head", "seat_force"], realisation="imu_seat",
                         x0="zero")
    keep = t > 5.0
    for name, ref in (("acc.head", plant["acc.head"]), ("seat_force", pad)):
        err = np.sqrt(np.mean((got[name][keep] - ref[keep]) ** 2) / np.mean(ref[keep] ** 2))
        assert err < 2e-3, (name, err)


@pytest.mark.parametrize(("fs", "seed"), [(1000.0, 9), (400.0, 10)])
def test_axle_driven_matches_independent_plant(paper_model, fs, seed):
    """Axle IMUs drive the motorcycle from the wheels. The "measured" wheel accelerations come from
    an independent plant (exact steady state of an analytic multi-sine road, see plants.py)."""
    from support.plants import MultiSine, steady_state_road_plant

    rng = np.random.default_rng(seed)
    t = np.arange(int(12 * fs)) / fs
    plant = steady_state_road_plant(paper_model, [MultiSine.random(rng), MultiSine.random(rng)], t)
    axles = prescribed_motion_state_space(paper_model, ["front_wheel", "rear_wheel"])
    got = simulate(axles, t, np.column_stack([plant["acc.front_wheel"], plant["acc.rear_wheel"]]),
                   outputs=["acc.seat", "acc.head"], x0="zero")
    keep = t > 2.0  # past the start-up transient
    for name in ("acc.seat", "acc.head"):
        err = np.sqrt(np.mean((got[name][keep] - plant[name][keep]) ** 2)) / np.sqrt(np.mean(plant[name][keep] ** 2))
        assert err < 1e-2, name


def test_prescribed_motion_is_drift_free(paper_model):
    """A constant accelerometer bias (gravity left in, 0.05 m/s^2 offset) gives a bounded static
    deflection, not a drifting displacement."""
    imu = prescribed_motion_state_space(paper_model, ["seat"])
    t = np.arange(0, 600, 0.01)  # 10 minutes at 100 Hz
    res = simulate(imu, t, np.full(t.size, 0.05), outputs=["rel_disp.head", "acc.head"], x0="zero")
    assert np.max(np.abs(res["rel_disp.head"])) < 1e-4
    assert abs(res["acc.head"][-1] - 0.05) < 1e-9  # head follows the (biased) seat at DC
    assert np.ptp(res["rel_disp.head"][t > 300]) < 1e-12


def test_bad_time_inputs(road_ss):
    t = np.arange(10) / 100.0
    with pytest.raises(ValueError, match="expected shape"):
        simulate(road_ss, t, np.zeros((10, 3)))
    with pytest.raises(ValueError, match="NaN or Inf"):
        simulate(road_ss, t, np.full((10, 2), np.nan))
    with pytest.raises(ValueError, match="strictly increasing"):
        simulate(road_ss, t[::-1], np.zeros((10, 2)))
    st = StreamingSimulator(road_ss)
    st.reset(0.0, [0, 0])
    with pytest.raises(ValueError, match="expected a time after"):
        st.step(0.0, [0, 0])


@pytest.mark.parametrize("dt", [1e-5, 2e-4, 1e-3, 1 / 237, 0.05])
def test_modal_discretisation_equals_block_exponential(paper_model, road_ss, dt):
    """The stepper's closed-form per-mode FOH (for jittered stamps) against Van Loan's expm."""
    from moto_vib_ros.dynamics.statespace import ModalForm, discretize_foh, discretize_foh_modal

    for ss in (road_ss, prescribed_motion_state_space(paper_model, ["seat"])):
        a, b = discretize_foh(ss, dt), discretize_foh_modal(ModalForm.of(ss), dt)
        for x, y in ((a.Ad, b.Ad), (a.B0, b.B0), (a.B1, b.B1)):
            assert np.max(np.abs(x - y)) <= 1e-11 * np.max(np.abs(x))
