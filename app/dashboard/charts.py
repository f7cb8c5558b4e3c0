"""The dashboard's charts, built from the data the pages read (``app.dashboard.data``)."""

from __future__ import annotations

import math
from typing import Any

from markupsafe import Markup

from app.dashboard.data import criteria, measured_outputs, passed_at, response
from app.dashboard.svg import (
    PALETTE,
    VERDICT_COLOURS,
    Band,
    Bar,
    HLine,
    Series,
    bar_chart,
    histogram,
    interval_chart,
    line_chart,
    short,
)
from app.schemas.exceedance import ExceedanceOut
from app.schemas.models import ModelOut
from app.schemas.monitoring import ParameterEstimate, StateOut
from app.schemas.reliability import ReliabilityOut, SpeedLimitsOut


def _colour(i: int) -> str:
    return PALETTE[i % len(PALETTE)]


def utilisation_over_time(passages: list[dict[str, Any]], warning: float) -> Markup | None:
    """One line per criterion: utilisation of each passage (oldest first) against its time,
    the limit at 1 and the warning band [``warning``, 1)."""
    names = criteria(passages)
    if not names:
        return None
    xs = [passed_at(p).timestamp() for p in passages]
    ids = ",".join(p["id"] for p in passages)
    series = []
    for i, name in enumerate(names):
        values = [(r or {}).get("utilisation") for r in (response(p, name) for p in passages)]
        series.append(Series(short(name), xs, values, _colour(i), points=len(passages) < 3,
                             attrs={"data-criterion": name}, with_xs=False))
    return line_chart(
        "utilisation", "Utilisation per criterion", series, "passed at (UTC)",
        "utilisation (characteristic / limit)",
        hlines=[HLine(1.0, "limit", VERDICT_COLOURS["fail"], dashed=False)],
        bands=[Band("warning", VERDICT_COLOURS["warning"], low=warning, high=1.0)],
        x_time=True, y_low=0.0, attrs={"data-passage-ids": ids})


def measured_vs_predicted(passages: list[dict[str, Any]]) -> list[tuple[str, Markup]]:
    """Per measured output: the measured values (points), the predicted expected value
    (line) and the 90 % predictive interval (band) of the passages that measured it."""
    out = []
    for name in measured_outputs(passages):
        rows = [(p, r) for p in passages if (r := response(p, name)) is not None
                and r.get("measured") is not None]
        xs = [float(i + 1) for i in range(len(rows))]
        unit = rows[0][1]["unit"]
        predicted = [r["value"] for _, r in rows]
        measured = [r["measured"] for _, r in rows]
        chart = line_chart(
            f"measured-{name}", f"Measured against predicted: {name}",
            [Series("predicted", xs, predicted, PALETTE[0]),
             Series("measured", xs, measured, PALETTE[1], points=True,
                    attrs={"data-passage-ids": ",".join(p["id"] for p, _ in rows)})],
            "measured passage (oldest first)", f"{short(name)} ({unit})",
            bands=[Band("interval_90", PALETTE[0], xs=xs,
                        lows=[r["interval_90"][0] for _, r in rows],
                        highs=[r["interval_90"][1] for _, r in rows])],
            y_low=0.0)
        out.append((name, chart))
    return out


def drift(state: StateOut) -> Markup | None:
    """The CUSUM statistics S+ and S- of each drift test against the threshold h."""
    if not state.drift_tests:
        return None
    bars = []
    for t in state.drift_tests:
        for side, value in (("S+", t.upper), ("S-", t.lower)):
            colour = VERDICT_COLOURS["fail" if value > t.threshold else "pass"]
            bars.append(Bar(f"{short(t.output)} {side}", value, colour,
                            {"data-output": t.output, "data-side": side}))
    threshold = state.drift_tests[0].threshold
    return bar_chart("drift", "Drift statistics against the threshold", bars,
                     "CUSUM statistic (units of z)",
                     hlines=[HLine(threshold, f"threshold h = {threshold:g}",
                                   VERDICT_COLOURS["fail"])])


def stiffness(state: StateOut, history: list[tuple[int, ParameterEstimate]]) -> Markup:
    """E with its 95 % interval: the prior (the inspected state, 0 passages), each earlier
    adoption (the adopted mean +- 1.96 std at the passage count it was learnt from), the
    estimate from the first n stored passages of this epoch (unlabelled points) and the
    current estimate at ``n_passages``."""
    e = state.elastic_modulus_pa
    points = [(0.0, e.prior_mean, e.prior_mean - 1.96 * e.prior_std,
               e.prior_mean + 1.96 * e.prior_std, "prior")]
    for a in reversed(state.adoptions):  # oldest first
        mean, std = a.adopted.elastic_modulus_pa, a.adopted.elastic_modulus_std_pa
        points.append((float(a.n_passages), mean, mean - 1.96 * std, mean + 1.96 * std,
                       f"adopted {a.adopted_at:%Y-%m-%d}"))
    points += [(float(n), h.mean, h.ci95[0], h.ci95[1], "") for n, h in history
               if n < state.n_passages]
    points.append((float(state.n_passages), e.mean, e.ci95[0], e.ci95[1], "now"))
    gpa = 1e-9
    return interval_chart(
        "stiffness", "E estimate with its 95 % interval against the passage count",
        [p[0] for p in points], [p[1] * gpa for p in points], [p[2] * gpa for p in points],
        [p[3] * gpa for p in points], [p[4] for p in points],
        "measured passages in the estimate", "E (GPa)")


def passage_utilisation(passage: dict[str, Any], warning: float) -> Markup | None:
    """One bar per response with a limit: its utilisation, coloured by its own verdict."""
    bars = []
    for r in passage["responses"]:
        u = r.get("utilisation")
        if u is None:
            continue
        verdict = "pass" if u < warning else "warning" if u < 1 else "fail"
        if not passage["in_domain"]:
            verdict = "unknown"
        bars.append(Bar(r["name"], u, VERDICT_COLOURS[verdict], {"data-criterion": r["name"]}))
    if not bars:
        return None
    return bar_chart("passage-utilisation", "Utilisation per criterion", bars,
                     "utilisation (characteristic / limit)",
                     hlines=[HLine(1.0, "limit", VERDICT_COLOURS["fail"], dashed=False)],
                     bands=[Band("warning", VERDICT_COLOURS["warning"], low=warning, high=1.0)])


def fleet_worst(rows: list[tuple[str, float | None, str]]) -> Markup:
    """Per bridge: its worst utilisation over the last passages, coloured by verdict."""
    bars = [Bar(bridge_id, value, VERDICT_COLOURS[verdict], {"data-bridge": bridge_id})
            for bridge_id, value, verdict in rows]
    return bar_chart("fleet-worst", "Worst utilisation over the last 1000 passages", bars,
                     "max utilisation", hlines=[HLine(1.0, "limit", VERDICT_COLOURS["fail"],
                                                      dashed=False)])


def model_skill(versions: list[ModelOut], metrics: dict[str, dict[str, dict[str, Any]]]
                ) -> Markup | None:
    """Held-out skill (R^2) of every output, the versions side by side (one colour each)."""
    outputs = list(dict.fromkeys(o for m in versions for o in metrics[m.version]))
    bars, groups = [], []
    for output in outputs:
        group = [m for m in versions if output in metrics[m.version]]
        for model in group:
            skill = metrics[model.version][output].get("skill")
            bars.append(Bar(f"v{model.version} {output}",
                            float(skill) if isinstance(skill, int | float) else None,
                            _colour(versions.index(model)),
                            {"data-version": model.version, "data-output": output}))
        groups.append((len(group), short(output)))
    if not bars:
        return None
    legend = [(f"v{m.version}" + (" (active)" if m.active else ""), _colour(i))
              for i, m in enumerate(versions)]
    return bar_chart("model-skill", "Held-out skill per output and version", bars,
                     "skill R^2", y_high=1.0, groups=groups, legend=legend)


def reliability(result: ReliabilityOut) -> Markup | None:
    """One-year reliability index per criterion with its EN 1990 target."""
    bars = []
    for c in result.results:
        if c.period is None:
            continue
        beta = c.period.reliability_index
        target = c.period.target_reliability_index
        meets = c.period.meets_target
        verdict = "unknown" if meets is None else "pass" if meets else "fail"
        attrs = {"data-criterion": c.criterion,
                 "data-target": "null" if target is None else repr(target)}
        bars.append(Bar(c.criterion, beta, VERDICT_COLOURS[verdict], attrs))
    if not bars:
        return None
    targets = sorted({c.period.target_reliability_index for c in result.results
                      if c.period is not None and c.period.target_reliability_index is not None})
    finite = [b.value for b in bars if b.value is not None and math.isfinite(b.value)]
    return bar_chart("reliability", "One-year reliability index per criterion", bars,
                     "beta (1 year)",
                     hlines=[HLine(t, f"target {t:g}", "#444") for t in targets],
                     y_low=min([0.0, *finite]))


def speed_curve(result: SpeedLimitsOut) -> Markup | None:
    """One-year reliability index against speed per criterion, with its target."""
    if not result.criteria:
        return None
    series = [Series(short(c.criterion), result.speeds_kmh, list(c.reliability_index),
                     _colour(i), attrs={"data-criterion": c.criterion})
              for i, c in enumerate(result.criteria)]
    targets = sorted({c.target_reliability_index for c in result.criteria
                      if c.target_reliability_index is not None})
    lines = [HLine(t, f"target {t:g}", "#444") for t in targets]
    return line_chart("speed-curve", "One-year reliability index against speed", series,
                      "speed (km/h)", "beta (1 year)", hlines=lines)


def exceedance(result: ExceedanceOut) -> Markup:
    """Histogram of the sampled response with the limit."""
    return histogram("exceedance", f"Sampled {result.response}", result.histogram.edges,
                     result.histogram.counts, result.limit,
                     f"{short(result.response)} ({result.unit})")
