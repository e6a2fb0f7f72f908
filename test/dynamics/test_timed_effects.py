"""A model whose effects change during the ride, integrated regime by regime (simulate_model, `moto-vib
simulate`, the live pipeline) against a SYNTHETIC plant solved exactly (test/support/effect_plants.py:
steady states from the impedance matrix, and the free response after each change from the plant's own modes,
its state continuous through the change; no time step)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from moto_vib_ros import topics as T
from moto_vib_ros.cli import main
from moto_vib_ros.dynamics.nonlinear import simulate_model
from moto_vib_ros.live.pipeline import LivePipeline, PipelineConfig
from moto_vib_ros.model import load_model, save_model
from moto_vib_ros.model.effects import CoulombFriction, ElementChange
from moto_vib_ros.model.netlist import TimedEffect

from support.effect_plants import switched_plant
from support.plants import MultiSine, Plant

FS = 400.0
OUTPUTS = ["acc.seat", "acc.head", "seat_force"]
KEYS = ("seat", "head", "force")
CHANGE = ElementChange("seat_cushion", stiffness_factor=0.6, damping_factor=0.7)


def _road(seed: int = 5) -> MultiSine:
    return MultiSine.random(np.random.default_rng(seed), f_lo=0.4, f_hi=22.0, n=90, rms_m=4e-3)


def _timed(from_s: float, until_s: float = np.inf):
    return replace(load_model(), timed=(TimedEffect(CHANGE, from_s, until_s),))


def _errors(y: np.ndarray, truth: dict[str, np.ndarray], spans: list[tuple[float, float]]) -> np.ndarray:
    """Relative r.m.s. error of each output (columns) on each span [s] (rows), over the ride's r.m.s."""
    out = np.empty((len(spans), len(KEYS)))
    for j, key in enumerate(KEYS):
        rms = np.sqrt(np.mean(truth[key][int(5 * FS):] ** 2))
        for i, (a, b) in enumerate(spans):
            sl = slice(int(a * FS), int(b * FS))
            out[i, j] = np.sqrt(np.mean((y[sl, j] - truth[key][sl]) ** 2)) / rms
    return out


def test_each_change_keeps_the_state_and_is_as_exact_as_the_ride_around_it():
    road = _road()
    t = np.arange(0.0, 20.0, 1.0 / FS)
    plant = Plant.paper()
    truth = switched_plant([(0.0, plant), (10.0, plant.element_changed("seat_cushion", 0.6, 0.7)), (15.0, plant)],
                           road, road, t)
    u = np.column_stack([road(t), road(t)])
    y = simulate_model(_timed(10.0, 15.0), t, u, outputs=OUTPUTS).y
    err = _errors(y, truth, [(5.0, 10.0), (10.0, 10.5), (15.0, 15.5), (15.5, 20.0)])
    print(f"\nREGIMES relative error (rows: 5-10 s, the 0.5 s after each change, 15.5-20 s; seat, head, force):\n{err}")
    # the first-order hold of the road between samples is the only error: as large through a change as away
    assert err.max() < 0.01 and (err[1:3] <= 1.3 * err[[0, 3]].max(axis=0)).all(), err
    # the test can fail: the two models spliced without carrying the state miss the transient
    before = simulate_model(load_model(), t, u, outputs=OUTPUTS).y
    after = simulate_model(load_model().with_effects(CHANGE), t, u, outputs=OUTPUTS).y
    spliced = np.where(((t > 10.0) & (t <= 15.0))[:, None], after, before)
    assert (_errors(spliced, truth, [(10.0, 10.5)]) > 3 * err[1]).all()


def test_the_simulate_command_realises_the_regimes_of_a_model_file(tmp_path, capsys):
    road = _road(6)
    t = np.arange(0.0, 16.0, 1.0 / FS)
    plant = Plant.paper()
    truth = switched_plant([(0.0, plant), (8.0, plant.element_changed("seat_cushion", 0.6, 0.7))], road, road, t)
    csv = tmp_path / "road.csv"
    np.savetxt(csv, np.column_stack([t, road(t), road(t)]), delimiter=",", header="t,road_front,road_rear",
               comments="")
    model = save_model(_timed(8.0), tmp_path / "timed.yaml")
    assert main(["simulate", str(csv), "--model", str(model), "--out", str(tmp_path / "out.csv")]) == 0
    got = np.genfromtxt(tmp_path / "out.csv", delimiter=",", names=True)
    y = np.column_stack([got["accseat"], got["acchead"], got["seat_force"]])
    err = _errors(y, truth, [(4.0, 8.0), (8.0, 9.0), (9.0, 16.0)])
    assert err.max() < 0.01, err


def _live(model, t: np.ndarray, road: np.ndarray, blocks: int | None) -> np.ndarray:
    pipe = LivePipeline(PipelineConfig(mode="road"), model)
    pred: dict[str, dict[float, float]] = {k: {} for k in (T.PRED_SEAT_ACCEL, T.PRED_HEAD_ACCEL, T.PRED_SEAT_FORCE)}

    def keep(pubs) -> None:
        for p in pubs:
            if p.topic in pred:
                if hasattr(p, "stamps"):
                    pred[p.topic].update(zip(np.asarray(p.stamps).tolist(), np.asarray(p.values).tolist(),
                                             strict=True))
                else:
                    pred[p.topic][p.stamp] = p.value

    if blocks is None:
        for s, z in zip(t, road, strict=True):
            keep(pipe.push(T.ROAD_REAR, float(s), float(z)))
            keep(pipe.push(T.ROAD_FRONT, float(s), float(z)))
    else:
        for k in range(0, t.size, blocks):
            for s, z in zip(t[k:k + blocks], road[k:k + blocks], strict=True):
                keep(pipe.push(T.ROAD_REAR, float(s), float(z)))
            keep(pipe.push_block(T.ROAD_FRONT, t[k:k + blocks].tolist(), road[k:k + blocks].tolist()))
    assert pipe.diagnostics()["regime"]["from_s"] > 0.0
    return np.column_stack([[pred[tp][s] for s in t.tolist()] for tp in pred])


@pytest.mark.parametrize("blocks", [None, 37])
@pytest.mark.parametrize("law", [False, True])
def test_the_live_pipeline_switches_where_the_offline_realisation_does(blocks, law):
    """Sample by sample and in blocks (a change inside a block), a linear change and an element law from the
    change on (the law's feedback loop steps the rest): the node's predictions are simulate_model's."""
    t = 1000.0 + np.arange(0.0, 12.0, 1.0 / FS)  # epoch-like stamps: from_s counts from the first sample
    road = _road(7)(t - t[0])
    model = _timed(6.0) if not law else replace(load_model(), timed=(
        TimedEffect(CoulombFriction("seat_cushion", 20.0, 0.01), 6.0),))
    offline = simulate_model(model, t, np.column_stack([road, road]), outputs=OUTPUTS).y
    live = _live(model, t, road, blocks)
    scale = np.abs(offline).max(axis=0)
    assert (np.abs(live - offline).max(axis=0) <= 1e-6 * scale).all(), np.abs(live - offline).max(axis=0) / scale
    untimed = simulate_model(load_model(), t, np.column_stack([road, road]), outputs=OUTPUTS).y
    assert np.abs(live - untimed)[t - t[0] > 6.5].max() > 1e-2 * scale.min()  # it did change
