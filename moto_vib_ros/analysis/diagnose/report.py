"""``diagnosis.json``, ``report.md``, figures and ``augmented_model.yaml`` of one diagnosis."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

from moto_vib_ros.analysis.diagnose.by_regime import diagnose
from moto_vib_ros.analysis.html_report import write_html_report
from moto_vib_ros.model import Model, save_model
from moto_vib_ros.outputs import json_text, output_folder
from moto_vib_ros.progress import LazyBar


def make_diagnosis_report(bag: str | Path, out: str | Path, model: Model | None = None,
                          model_path: str | None = None, show_progress: bool = True,
                          window: tuple[float, float | None] | None = None, figures: bool = True) -> dict[str, Any]:
    """Run :func:`diagnose` and write ``diagnosis.json``, ``augmented_model.yaml``, ``report.md``, figures;
    ``window``: ``(start_s, duration_s or None)`` of the ride only (times in the outputs are from its start);
    ``figures``: draw them (a fifth of the bundled ride's command; a fleet may leave them out)."""
    from moto_vib_ros.analysis.diagnose.figures import diagnosis_figures

    out = Path(out)
    with LazyBar(show_progress, total=None, desc="diagnose", unit="step",
                 bar_format="{desc}: {n} steps [{elapsed}] {postfix}") as bar:
        result = diagnose(bag, model, lambda msg: bar.update(1, msg), window=window)
    final = result.final_model
    final = replace(final, name=f"{final.name}+diagnosed" if result.rounds else final.name,
                    source=(final.source + f" | effects fitted by moto-vib diagnose on {bag}").strip(" |"))
    with output_folder(out) as stage:
        save_model(final, stage / "augmented_model.yaml")
        doc = result.to_dict(model_in=model_path, model_out=str(out / "augmented_model.yaml"),
                             figures=diagnosis_figures(result, stage) if figures else [])
        if window is not None:
            doc["window"] = {"start_s": window[0], "duration_s": window[1]}
        (stage / "diagnosis.json").write_text(json_text(doc))
        (stage / "report.md").write_text(markdown(doc))
        write_html_report(stage / "report.md", f"Diagnosis: {Path(str(doc['bag'])).name}")
    return doc




# Long: the report's sections in the order they are read, one block each.
def markdown(res: dict[str, Any]) -> str:
    def fmt(x: Any) -> str:
        return "-" if x is None else f"{x:.4g}" if isinstance(x, float) else str(x)

    lines = [f"# Diagnosis of `{res['bag']}`", ""]
    if res.get("synthetic"):
        lines += ["**SYNTHETIC data** (the bag's metadata says so).", ""]
    if res.get("segments_note"):
        lines += [res["segments_note"], ""]
    lines += [f"Verdict: **{res['verdict']}**", "", "## Error before / after (held-out part, 0.5-20 Hz)", "",
              "| metric | before | after |", "|---|---|---|"]
    for k in ("seat_nrmse", "head_nrmse", "force_nrmse", "sth_eps", "am_eps"):
        lines.append(f"| {k} | {fmt(res['error_before'].get(k))} | {fmt(res['error_after'].get(k))} |")
    lines += ["", "## Effects added (forward selection)", ""]
    if not res["effects"]:
        lines.append("none")
    for e in res["effects"]:
        params = ", ".join(f"{k}={fmt(v)}" + (f" [{fmt(e['intervals'][k][0])}, {fmt(e['intervals'][k][1])}]"
                                              if k in e.get("intervals", {}) else "")
                           for k, v in e["parameters"].items())
        when = "" if "from_s" not in e and "until_s" not in e else (
            f" from {e.get('from_s', 0.0):g} s" + (f" until {e['until_s']:g} s" if "until_s" in e else ""))
        lines.append(f"- `{e['name']}`{when} ({params}): held-out cost {e['holdout_cost_before']:.4g} -> "
                     f"{e['holdout_cost_after']:.4g}, BIC {e['bic_before']:.1f} -> {e['bic_after']:.1f}")
        for alt in e.get("alternatives", []):
            how = ("the same in the band (fits as well)" if alt.get("same_in_band") else
                   "equally good on the held-out part")
            lines.append(f"  - {how}: `{alt['name']}` "
                         f"({', '.join(f'{k}={fmt(v)}' for k, v in alt['parameters'].items())})")
    if res["effects"]:
        lines += ["", "Brackets: 95 % intervals (cluster-robust over 3 s blocks; linear-stage fits and the "
                  "accepted element laws corrected for input noise by SIMEX)."]
    lines += stationarity_lines(res.get("stationarity", {}), res.get("regimes"))
    lines += regime_lines(res.get("regimes"))
    if res.get("tracks"):
        lines += ["", "## Over the ride", "", "Each found parameter refitted on windows of the ride (95 % "
                  "intervals); it drifts when the windows differ beyond their intervals (p < 0.01) by 5 % at least.",
                  ""]
        for tr in res["tracks"]:
            lo, hi = tr["trend_interval"]
            lines.append(f"- `{tr['effect']}` {tr['parameter']}: {fmt(min(tr['value']))} to {fmt(max(tr['value']))} "
                         f"over {len(tr['t_s'])} windows, {'drifts' if tr['drifts'] else 'constant'} "
                         f"(p = {tr['p_constant']:.2g}); trend {fmt(tr['trend_per_hour'])} per hour "
                         f"[{fmt(lo)}, {fmt(hi)}]")
    if res.get("not_reported"):
        lines += ["", "## Considered and not reported", ""]
        for n in res["not_reported"]:
            lines.append(f"- `{n['name']}` ({', '.join(f'{k}={fmt(v)}' for k, v in n['parameters'].items())}): "
                         f"{n['reason']}")
    if res.get("unexplained_residual"):
        lines += ["", "## Where the unexplained residual lives", "",
                  "| path | kind | band [Hz] (10-90 % of the power above noise) | peak [Hz] | resembles (share) |",
                  "|---|---|---|---|---|"]
        for u in res["unexplained_residual"]:
            band = "-" if not u["band_hz"] else f"{u['band_hz'][0]:g}-{u['band_hz'][1]:g}"
            like = "; ".join(f"{r['change']} ({r['share']:.2f})" for r in u["resembles"])
            lines.append(f"| {u['path']} | {u['kind']} | {band} | {fmt(u['peak_hz'])} | {like} |")
    lines += ["", "## Residual class by path", "", "| path | before | after |", "|---|---|---|"]
    for p, c in res["residual_class"]["before"].items():
        lines.append(f"| {p} | {c} | {res['residual_class']['after'].get(p, '-')} |")
    lines += ["", f"Augmented model: `{res['model']}` (load it with `--model`, or the node's `model` parameter).", ""]
    lines += [f"![{f}]({f})" for f in res.get("figures", [])]
    return "\n".join(lines) + "\n"


def regime_lines(reg: dict[str, Any] | None) -> list[str]:
    """The parts of a ride of several regimes, each diagnosed apart."""
    if not reg:
        return []
    lines = ["", "## The parts of the ride", ""]
    if reg.get("whole_ride"):
        w = reg["whole_ride"]
        lines += [f"The whole ride with one model: {w['verdict']} ({', '.join(w['effects']) or 'no effect'}); its "
                  "error changes during the ride, so each part was diagnosed on its own (the errors above are "
                  "those of the parts' held-out stretches).", ""]
    lines += ["| part [s] | diagnosed [s] | verdict | effects | head NRMSE before -> after |", "|---|---|---|---|---|"]
    for p in reg["parts"]:
        until = "end" if p["until_s"] is None else f"{p['until_s']:g}"
        head = " -> ".join("-" if h is None else f"{h:.4g}"
                           for h in (p["error_before"].get("head_nrmse"), p["error_after"].get("head_nrmse")))
        found = ", ".join(e["name"] + (f":{e['target']}" if e["target"] else "") for e in p["effects"]) or "-"
        lines.append(f"| {p['from_s']:g}-{until} | {p['diagnosed_s'][0]:g}-{p['diagnosed_s'][1]:g} | {p['verdict']} | "
                     f"{found} | {head} |")
    return lines


def stationarity_lines(st: dict[str, Any], reg: dict[str, Any] | None = None) -> list[str]:
    """The report's section on whether the residual changes during the ride (before and after the effects)."""
    after = st.get("after")
    if not after:
        return []
    lines = ["", "## One ride or several", ""]
    for when in ("before", "after"):
        s = st.get(when)
        if not s:
            continue
        what = "the model given" if when == "before" else "the augmented model"
        if s["stationary"]:
            lines.append(f"- With {what} the error beyond sensor noise is the same all through the ride "
                         f"({s['blocks']} blocks of {s['block_s']:g} s; no change of {s['min_cost_ratio']:g} x at "
                         f"p < {s['alpha']:g}).")
        for c in s["changes"]:
            lo, hi = c["interval_s"]
            lines.append(f"- With {what} the `{c['comparison']}` error changes x {c['cost_ratio']:.3g} at "
                         f"{c['at_s']:.1f} s [{lo:.1f}, {hi:.1f}] from the ride's start (p = {c['p_value']:.2g}).")
    if after["changes"] and not reg:
        lines.append("- The ride has parts the one model does not fit alike: a diagnosis of the whole ride "
                     "straddles them; diagnose each part on its own (`moto-vib diagnose --start S --duration D`).")
    return lines
