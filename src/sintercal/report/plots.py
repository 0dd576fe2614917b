"""Figures: posterior predictive, weighted corner plot, sigma/ESS per iteration, absorption, summary.

All functions take plain tables (pandas DataFrames as written by :mod:`sintercal.io.tables`) and an
output path, and return the path. The backend is forced to Agg (no display needed).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib import ticker  # noqa: E402
from matplotlib.layout_engine import PlaceHolderLayoutEngine  # noqa: E402

from ..config.parameters import MODEL_PARAMETERS  # noqa: E402

KELVIN = 273.15
_LABELS = {"neck_ratio": "neck ratio a/R [-]", "temperature": "temperature [°C]"}
#: A curve whose largest excursion from its start lies in this first fraction of the plotted time
#: span (a short pulse's temperature peak) is drawn on a log time axis.
LOG_TIME_FRACTION = 0.02
#: colours of the sintering stages in the strip under each predictive panel
REGIME_COLOURS = {"no contact": "0.85", "adhesive": "C7", "visco-elastic": "C1", "viscous": "C2",
                  "cap": "C4"}
#: height of that strip, as a fraction of the axes
REGIME_STRIP = 0.04
#: the iterations plot draws a parameter's 5-95 % range as a band rather than bars beyond this
MANY_ITERATIONS = 30
#: a log axis spanning less than this ratio is labelled like a linear one
FEW_DECADES = 30.0


def _save(fig, path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if isinstance(fig.get_layout_engine(), PlaceHolderLayoutEngine):
        # what tight_layout() leaves behind: it lays nothing out, yet savefig would draw the whole
        # figure once more for it before rendering (without it: one draw, the same pixels)
        fig.set_layout_engine(None)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _display(g: pd.DataFrame, column: str) -> np.ndarray:
    """Values of ``column`` as shown: temperatures in °C (tables written in K are converted)."""
    values = g[column].to_numpy(float)
    return values - KELVIN if len(g) and g["unit"].iloc[0] == "K" else values


def parameter_unit(name: str, units: dict | None = None) -> str | None:
    """Unit of a calibrated parameter: ``units[name]``, else the registry's unit of ``name`` or of
    the model parameter it is a per-experiment copy of (``fluidity_e19`` -> ``1/(Pa s)``)."""
    if units and name in units:
        return units[name]
    if name in MODEL_PARAMETERS:
        return MODEL_PARAMETERS[name].unit
    stems = [m for m in MODEL_PARAMETERS if name.startswith(m + "_")]
    return MODEL_PARAMETERS[max(stems, key=len)].unit if stems else None


def _parameter_label(name: str, units: dict | None = None) -> str:
    unit = parameter_unit(name, units)
    return f"{name} [{unit}]" if unit else name


def needs_log_time(t, y) -> bool:
    """Whether a curve ``y(t)`` needs a log time axis: its largest excursion from ``y[0]`` comes in
    the first :data:`LOG_TIME_FRACTION` of the time span (a pulse much shorter than the record)."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    ok = np.isfinite(y)
    if ok.sum() < 3 or t[ok].max() <= 0:
        return False
    t, y = t[ok], y[ok]
    peak = t[np.argmax(np.abs(y - y[0]))]
    return bool(peak - t[0] < LOG_TIME_FRACTION * (t[-1] - t[0]))


def _log_time_axis(ax, t_min: float, t_max: float) -> None:
    """A log time axis with labels at the decades only (1e-4 s, 1e-3 s, ...), none at 0."""
    ax.set_xscale("log")
    ax.set_xlim(t_min, t_max)
    ax.xaxis.set_major_locator(ticker.LogLocator(base=10.0, numticks=12))
    ax.xaxis.set_major_formatter(ticker.LogFormatterSciNotation(base=10.0))
    ax.xaxis.set_minor_locator(ticker.LogLocator(base=10.0, subs=np.arange(2, 10) * 0.1, numticks=12))
    ax.xaxis.set_minor_formatter(ticker.NullFormatter())


def _predictive_axes(ax, g, obs, title=None):
    """Posterior band, median and best sample on the model's own grid; the data as points."""
    if "grid" in g:
        model, data = g[g["grid"] == "model"], g[g["grid"] == "data"]
    else:  # tables without the model grid: the curves at the data's times
        model = data = g
    model = model.sort_values("time_s")
    t = model["time_s"].to_numpy(float)
    log = needs_log_time(t, _display(model, "q50"))
    if log:  # t = 0 has no place on a log axis
        model, data = model[model["time_s"] > 0], data[data["time_s"] > 0]
        t = model["time_s"].to_numpy(float)
    ax.fill_between(t, _display(model, "q05"), _display(model, "q95"), color="C0", alpha=0.3, lw=0,
                    label="posterior 5–95 %")
    if "q05_measured" in data and data["q05_measured"].notna().any():
        # the band of a new measurement exists at the measured times only: a bar at each, not a
        # band interpolated across gaps the model may jump through
        ax.vlines(data["time_s"], _display(data, "q05_measured"), _display(data, "q95_measured"),
                  color="0.55", lw=1.5, alpha=0.5, label="new measurement 5–95 %")
    ax.plot(t, _display(model, "q50"), color="C0", label="posterior median")
    ax.plot(t, _display(model, "best"), color="C3", lw=1, ls="--", label="best sample")
    ax.plot(data["time_s"], _display(data, "experiment"), "k.", ms=3, label="experiment")
    ax.set_xlabel("time [s]")
    ax.set_ylabel(_LABELS.get(obs, obs))
    if log and len(t):
        _log_time_axis(ax, float(t.min()), float(max(t.max(), data["time_s"].max() if len(data) else 0)))
    if "regime" in model and len(t):
        _regime_strip(ax, t, model["regime"].fillna("").astype(str).to_numpy())
    if title:
        ax.set_title(title, fontsize=9)


def regime_spans(t, regime):
    """``[(stage, t_start, t_end)]``: the runs of equal stage along the output rows (each row's
    stage holds until the next row)."""
    spans = []
    for i, name in enumerate(regime):
        end = t[i + 1] if i + 1 < len(t) else t[i]
        if spans and spans[-1][0] == name:
            spans[-1][2] = end
        else:
            spans.append([name, t[i], end])
    return [tuple(s) for s in spans]


def _regime_strip(ax, t, regime) -> None:
    """The best sample's sintering stage as a coloured strip along the bottom of the axes."""
    strip = ax.get_xaxis_transform()  # x in data, y in axes fraction
    seen = set()
    for name, t0, t1 in regime_spans(np.asarray(t, float), regime):
        if not name:
            continue
        ax.fill_between([t0, t1], 0.0, REGIME_STRIP, transform=strip, lw=0,
                        color=REGIME_COLOURS.get(name, "k"),
                        label=None if name in seen else f"stage: {name} (best sample)")
        seen.add(name)


def _figure_legend(fig, axes, where="outside lower center", fontsize=7) -> None:
    """One legend for the figure with every label of every panel once (each panel may draw
    stages or bands the others lack); needs a constrained layout for ``outside`` places."""
    entries = {}
    for ax in axes:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            entries.setdefault(label, handle)
    if entries:
        fig.legend(list(entries.values()), list(entries), loc=where, fontsize=fontsize,
                   ncol=min(len(entries), 4), frameon=False)


def predictive_layout(predictive: pd.DataFrame) -> dict:
    """``{(dataset, observable): (row, column)}`` of the predictive figure's panels: one row per
    observable and one column per experiment, so that a row compares one observable across the
    experiments (a joint case's five energies); a single experiment's observables side by side."""
    datasets = sorted(predictive["dataset"].unique())
    observables = sorted(predictive["observable"].unique())
    if len(datasets) == 1:
        return {(datasets[0], obs): (0, j) for j, obs in enumerate(observables)}
    present = set(predictive.groupby(["dataset", "observable"]).groups)
    return {(ds, obs): (i, j) for i, obs in enumerate(observables) for j, ds in enumerate(datasets)
            if (ds, obs) in present}


def plot_predictive(predictive: pd.DataFrame, path, title: str = "") -> Path:
    """Neck ratio and temperature vs time: experiment, posterior median and 5–95 % band, best sample
    (the model on its own output grid, :func:`sintercal.predictive.case_predictive_table`); the
    panels laid out by :func:`predictive_layout`, a panel no experiment fills left out."""
    layout = predictive_layout(predictive)
    rows = 1 + max(r for r, _ in layout.values())
    cols = 1 + max(c for _, c in layout.values())
    fig, axes = plt.subplots(rows, cols, figsize=(4.6 * cols, 3.6 * rows + 0.8), squeeze=False,
                             layout="constrained")
    for (ds, obs), g in predictive.groupby(["dataset", "observable"], sort=True):
        _predictive_axes(axes[layout[ds, obs]], g, obs, f"{ds}: {obs}")
    used = set(layout.values())
    for r in range(rows):
        for c in range(cols):
            if (r, c) not in used:
                axes[r, c].set_visible(False)
    _figure_legend(fig, [axes[rc] for rc in sorted(used)])
    fig.suptitle(title)
    return _save(fig, path)


def _parameter_axis(axis, log: bool, view=None) -> None:
    """Few, short tick labels: three per linear axis, decades on a log axis (three plain ones
    where the axis, ``view = (low, high)``, spans less than :data:`FEW_DECADES`)."""
    if log and view is not None and view[1] < FEW_DECADES * view[0]:
        log = False  # a posterior narrower than that holds no decade to label
    if log:
        axis.set_major_locator(ticker.LogLocator(base=10.0, numticks=4))
        axis.set_major_formatter(ticker.LogFormatterSciNotation(base=10.0))
        # no minor ticks: unreadable at a corner panel's size, and most of its drawing time
        axis.set_minor_locator(ticker.NullLocator())
    else:
        axis.set_major_locator(ticker.MaxNLocator(3))
        axis.set_minor_locator(ticker.NullLocator())  # a log axis' minor labels would crowd them
        # three significant digits on every label: no offset text ("x10^-2") to collide with the label
        axis.set_major_formatter(ticker.FuncFormatter(lambda v, _: f"{v:.3g}"))


def posterior_range(x, w, log: bool = False, mass: float = 0.99, pad: float = 0.1) -> tuple:
    """The axis range of a weighted posterior: its central ``mass`` interval widened by ``pad``
    of its width on each side (in log for a log-scale parameter), so that one heavy sample's
    spike does not squeeze the posterior into a pixel of the box."""
    from sintercal.calibration.posterior import weighted_quantiles

    x, w = np.asarray(x, float), np.asarray(w, float)
    ok = np.isfinite(x) & (w > 0) & ((x > 0) if log else True)
    v = np.log(x[ok]) if log else x[ok]
    lo, hi = weighted_quantiles(v, w[ok] / w[ok].sum(), [(1 - mass) / 2, (1 + mass) / 2])
    width = hi - lo if hi > lo else max(abs(hi), 1.0) * 1e-3
    lo, hi = lo - pad * width, hi + pad * width
    return (float(np.exp(lo)), float(np.exp(hi))) if log else (float(lo), float(hi))


def _mark_box(ax, bounds, view, log: bool) -> None:
    """The calibration box on a posterior's axis: a dashed line at each bound in view, and the
    box in the panel's title (the axis shows the posterior, not the box)."""
    lo, hi = bounds
    for b in (lo, hi):
        if view[0] <= b <= view[1]:
            ax.axvline(b, color="0.4", ls="--", lw=0.8, label="box bound")
    fmt = (lambda v: f"{v:.2g}") if log else (lambda v: f"{v:.3g}")
    ax.set_title(f"box {fmt(lo)} – {fmt(hi)}", fontsize=7)


#: the corner plot's scatter panels draw at most about this many samples; beyond it the lighter
#: ones are thinned in proportion to their weight (:func:`thin_by_weight`)
CORNER_MAX_POINTS = 5000


def thin_by_weight(w, n_max: int) -> tuple[np.ndarray, np.ndarray]:
    """At most about ``n_max`` of the weighted samples ``w`` whose weighted distribution is that of
    all of them: ``(indices, weights)``.

    Every sample of weight at least a threshold ``c`` is kept with its weight; of the lighter
    ones, taken in their order, one is kept per ``c`` of their running weight (systematic
    sampling, no random numbers), each with weight ``c``: a light sample is kept in proportion to
    its weight, so the weight the thinned set puts in any region is that of all samples, up to a
    sampling spread of a few ``c``. ``c`` is the smallest threshold that keeps no more than
    ``n_max``. Samples of zero weight are dropped (all of them kept when none carries weight: there
    is nothing to thin by); with no more than ``n_max`` samples every one is returned as it is.
    """
    w = np.where(np.isfinite(np.asarray(w, float)), np.asarray(w, float), 0.0)
    if w.size <= n_max:
        return np.arange(w.size), w
    positive = w[w > 0]
    if not positive.size:  # no weight anywhere (every sample failed): nothing to thin by
        return np.arange(w.size), w

    def kept(c: float) -> float:
        with np.errstate(over="ignore"):  # inf: far more than n_max
            return np.count_nonzero(w >= c) + positive[positive < c].sum() / c

    # at c = sum / n_max every sample is light and n_max are kept
    lo, hi = float(positive.min()), max(float(positive.max()), float(positive.sum()) / n_max)
    if kept(lo) <= n_max:  # few weighted samples: all of them, none of the weightless
        index = np.flatnonzero(w > 0)
        return index, w[index]
    lo, hi = np.log(lo), np.log(hi)  # the lightest weights may be subnormal
    for _ in range(60):  # kept(c) falls as c rises: bisect in log c
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if kept(np.exp(mid)) <= n_max else (mid, hi)
    c = float(np.exp(hi))
    heavy = w >= c
    light = np.flatnonzero((w > 0) & ~heavy)
    counts = np.floor(np.cumsum(w[light]) / c + 0.5)
    picked = light[np.diff(counts, prepend=0.0) > 0]
    index = np.sort(np.r_[np.flatnonzero(heavy), picked])
    return index, np.where(heavy[index], w[index], c)


def plot_corner(samples: pd.DataFrame, names, path, weight_column: str = "posterior_weight",
                log_scale=(), units: dict | None = None, bounds: dict | None = None) -> Path:
    """Weighted corner plot of the pooled samples (marker size and colour ~ weight).

    The histograms on the diagonal weigh every sample; the scatter panels draw at most about
    :data:`CORNER_MAX_POINTS` (:func:`thin_by_weight`, the figure says how many). Every axis
    spans the posterior's range (:func:`posterior_range`), not the calibration box; ``bounds``
    (``{name: (lower, upper)}``) marks the box on the diagonal's histograms. Axis labels carry
    each parameter's unit (``units``, else the parameter registry's); log-scale parameters are
    drawn on log axes.
    """
    names = list(names)
    w = samples[weight_column].to_numpy(float)
    w = np.where(np.isfinite(w), w, 0.0)
    drawn, w_drawn = thin_by_weight(w, CORNER_MAX_POINTS)
    by_weight = np.argsort(w_drawn)  # the heaviest drawn last, on top
    order, w_order = drawn[by_weight], w_drawn[by_weight]
    view = {n: posterior_range(samples[n], w, n in log_scale) for n in names}
    p = len(names)
    fig = plt.figure(figsize=(2.4 * p + 1.2, 2.4 * p + 1.2))
    grid = fig.add_gridspec(p, p)
    if drawn.size < w.size and p > 1:  # in the empty upper triangle
        how = ("those of zero weight left out" if drawn.size == np.count_nonzero(w > 0) else
               "the lighter thinned in proportion to their weight")
        fig.text(0.98, 0.98, f"scatter: {drawn.size} of {w.size} samples, {how}\n"
                 "histograms: every sample", ha="right", va="top", fontsize=9)
    for i, yi in enumerate(names):
        for j, xj in enumerate(names):
            if j > i:  # the upper triangle stays empty
                continue
            ax = fig.add_subplot(grid[i, j])
            x = samples[xj].to_numpy(float)
            if i == j:
                lo, hi = view[xj]
                bins = np.geomspace(lo, hi, 25) if xj in log_scale else np.linspace(lo, hi, 25)
                inside = (x >= lo) & (x <= hi)
                ax.hist(x[inside], bins=bins, weights=w[inside], color="C0")
                ax.set_yticks([])
                if bounds and xj in bounds:
                    _mark_box(ax, bounds[xj], view[xj], xj in log_scale)
            else:
                y = samples[yi].to_numpy(float)
                ax.scatter(x[order], y[order], c=w_order, vmin=w.min(), vmax=w.max(),
                           s=4 + 60 * w_order / max(w.max(), 1e-300), cmap="viridis", lw=0)
                if yi in log_scale:
                    ax.set_yscale("log")
                ax.set_ylim(*view[yi])
                _parameter_axis(ax.yaxis, yi in log_scale, view[yi])
            if xj in log_scale:
                ax.set_xscale("log")
            ax.set_xlim(*view[xj])
            _parameter_axis(ax.xaxis, xj in log_scale, view[xj])
            if i == p - 1:
                ax.set_xlabel(_parameter_label(xj, units), fontsize=9)
                ax.tick_params(axis="x", labelrotation=45)
            else:
                ax.set_xticklabels([])
            if j == 0 and i > 0:
                ax.set_ylabel(_parameter_label(yi, units), fontsize=9)
            elif j > 0 and i != j:
                ax.set_yticklabels([])
            ax.tick_params(labelsize=8)
    fig.tight_layout(h_pad=0.3, w_pad=0.3)
    return _save(fig, path)


def plot_iterations(iterations: pd.DataFrame, names, path, log_scale=None,
                    units: dict | None = None) -> Path:
    """β (or σ), the tempering rule (pooled ESS / N vs its target), the stopping rule (pooled
    ESS vs ``posterior_ess`` at β = 1) per iteration, and each parameter's posterior per iteration.

    A parameter is drawn as its median with the 5–95 % range (``q05_``/``q50_``/``q95_`` columns of
    :func:`sintercal.io.tables.iterations_table`),
    which stays inside the calibration box -- a mean minus a standard deviation of a log-scale
    parameter would go negative: error bars, or a band beyond ``MANY_ITERATIONS`` iterations.
    Log-scale parameters (``log_scale``; default: those whose range over the iterations spans
    more than two decades) are drawn on log axes.
    """
    names = list(names)
    n_panels = 3 + len(names)
    ncols = min(n_panels, 5)
    nrows = (n_panels + ncols - 1) // ncols
    fig = plt.figure(figsize=(2.8 * ncols, 2.8 * nrows))
    grid = fig.add_gridspec(nrows, ncols)  # the last row's empty cells get no axes
    axes = [[fig.add_subplot(grid[k // ncols, k % ncols]) for k in range(n_panels)]]
    it = iterations["iteration"].to_numpy()
    ms = 2.5 if it.size > MANY_ITERATIONS else 6.0  # markers that do not merge on a long run
    ax = axes[0][0]
    beta = iterations["beta"].to_numpy(float) if "beta" in iterations else np.full(it.size, np.nan)
    bayesian = bool(np.all(np.isfinite(beta)))
    if bayesian:  # the tempering exponent, 1 at the posterior
        ax.plot(it, beta, "o-", ms=ms)
        ax.axhline(1.0, color="k", ls="--", lw=0.8, label="β = 1: the posterior")
        ax.set_ylim(0, 1.05)
        ax.set_ylabel("tempering exponent β [-]")
        ax.legend(fontsize=6, loc="lower right")
    else:  # grainlearning: the ESS-chosen noise multiplier
        ax.semilogy(it, iterations["sigma"], "o-", ms=ms)
        ax.set_ylabel("σ [-]")
    ax.set_xlabel("iteration [-]")
    ax = axes[0][1]  # the tempering rule: each step raises beta until ESS / N falls to the target
    ess = iterations["ess_per_iteration_n"].to_numpy(float)
    ax.plot(it, ess, "o-", ms=ms, label="ESS / N per iteration")
    ax.plot(it, iterations["ess_target"], "k--", label="tempering target")
    ax.set_ylim(0, max(1.0, float(np.nanmax(ess)) * 1.05))
    ax.set_xlabel("iteration [-]")
    ax.set_ylabel("pooled ESS / N [-]")  # N: samples per iteration; pooled, so it may exceed 1
    ax.legend(fontsize=6)
    ax = axes[0][2]  # the stopping rule: beta = 1 and a pooled ESS of posterior_ess samples
    pooled = iterations["ess_pooled"].to_numpy(float)
    ax.plot(it, pooled, "o-", ms=ms, color="C0", label="pooled ESS")
    at_one = beta == 1.0 if bayesian else np.zeros(it.size, dtype=bool)
    ax.plot(it[at_one], pooled[at_one], "o", ms=ms, color="C2", label="pooled ESS at β = 1")
    if "posterior_ess" in iterations:
        ax.axhline(float(iterations["posterior_ess"].iloc[0]), color="k", ls="--", lw=0.8,
                   label="stop: ≥ posterior_ess at β = 1")
    done = iterations["converged"].to_numpy(bool) if "converged" in iterations else at_one & False
    if done.any():
        ax.axvline(it[done][0], color="C2", ls=":", lw=1, label=f"stopped (iteration {it[done][0]})")
    ax.set_ylim(bottom=0)
    ax.set_xlabel("iteration [-]")
    ax.set_ylabel("pooled ESS [samples]")
    ax.legend(fontsize=6)
    for ax in axes[0]:
        ax.xaxis.set_major_locator(ticker.MaxNLocator(integer=True))
    for ax, name in zip(axes[0][3:], names):
        mid = iterations[f"q50_{name}"].to_numpy(float)
        lo, hi = iterations[f"q05_{name}"].to_numpy(float), iterations[f"q95_{name}"].to_numpy(float)
        log = (name in log_scale) if log_scale is not None else \
            bool(np.all(lo > 0) and np.nanmax(hi) / np.nanmin(lo) > 100)
        if log:
            ax.set_yscale("log")
        if it.size > MANY_ITERATIONS:  # bars of a long run merge into a block: a band reads
            ax.fill_between(it, lo, hi, color="C0", alpha=0.3, lw=0, label="5–95 %")
            ax.plot(it, mid, "-", color="C0", lw=1, label="median")
        else:
            ax.errorbar(it, mid, yerr=[mid - lo, hi - mid], fmt="o-", capsize=2, label="median, 5–95 %")
        ax.set_title(name, fontsize=8)
        ax.set_xlabel("iteration [-]")
        ax.set_ylabel(f"[{parameter_unit(name, units) or '-'}]", fontsize=7)
        ax.tick_params(labelsize=6)
    if names:
        axes[0][3].legend(fontsize=6)
    fig.tight_layout()
    return _save(fig, path)


def plot_absorption(raytrace: pd.DataFrame, table: pd.DataFrame, path, title: str = "") -> Path:
    """Absorbed fractions e1, e2 vs r = δ/(2R): traced points (± 2 SE of the total) and the table
    the DEM uses (the fit, tabulated)."""
    fig, ax = plt.subplots(figsize=(5, 3.6))
    for k, c in ((1, "C0"), (2, "C1")):
        ax.errorbar(raytrace["overlap_ratio"], raytrace[f"e_abs_particle{k}"],
                    yerr=2 * raytrace["std_error"], fmt="o", ms=3, color=c,
                    label=f"ray trace, particle {k}")
        ax.plot(table["overlap_ratio"], table[f"e_abs_particle{k}"], "-", color=c,
                label=f"table used, particle {k}")
    ax.set_xlabel("r = δ/(2R) [-]")
    ax.set_ylabel("absorbed fraction [-]")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return _save(fig, path)


#: above this many series, summary.png shows each series' fit as a bar, not its curves
SUMMARY_MAX_CURVES = 16


def fit_overview_rows(panels) -> list[tuple[str, str, float, float, int]]:
    """Per series of ``panels`` (``(case, observable, dataset, predictive rows)``, as
    :func:`plot_summary` groups them): ``(label, observable, rmse, inside, n)``, the posterior
    median's RMSE against the measured points (the series' unit; K for temperatures) and the
    share of those points inside the 5–95 % band of a new measurement (the posterior band where a
    table has none)."""
    rows = []
    for case, obs, ds, g in panels:
        data = g[g["grid"] == "data"] if "grid" in g else g
        y, med = data["experiment"].to_numpy(float), data["q50"].to_numpy(float)
        ok = np.isfinite(y) & np.isfinite(med)
        lo, hi = ("q05_measured", "q95_measured") if ("q05_measured" in data
                                                      and data["q05_measured"].notna().all()) else ("q05", "q95")
        inside = (data[lo].to_numpy(float) <= y) & (y <= data[hi].to_numpy(float))
        n = int(ok.sum())
        rows.append((case if ds == case else f"{case}: {ds}", obs,
                     float(np.sqrt(np.mean((med[ok] - y[ok]) ** 2))) if n else float("nan"),
                     float(inside[ok].mean()) if n else float("nan"), n))
    return rows


def _fit_overview(fig, panels) -> None:
    """One panel per observable: each series' RMSE as a bar, red where fewer of its points lie
    inside the band of a new measurement than a 90 % band lets pass (the checks' binomial limit,
    :func:`sintercal.calibration.checks.band_limit`), the share inside written beside it."""
    from sintercal.calibration.checks import band_limit

    rows = fit_overview_rows(panels)
    observables = [o for o in _LABELS if any(r[1] == o for r in rows)]
    axes = fig.subplots(1, len(observables), squeeze=False)[0]
    for ax, obs in zip(axes, observables):
        mine = [r for r in rows if r[1] == obs][::-1]  # the first series on top
        rmse = [r[2] for r in mine]
        low = [r[3] < band_limit(r[4]) for r in mine]
        ax.barh(range(len(mine)), rmse, color=["C3" if f else "C0" for f in low], height=0.7)
        for k, r in enumerate(mine):
            ax.text(r[2], k, f" {100 * r[3]:.0f} %", va="center", fontsize=6)
        ax.set_yticks(range(len(mine)), [r[0] for r in mine], fontsize=6)
        ax.set_ylim(-0.6, len(mine) - 0.4)
        ax.set_xlim(0, 1.25 * max([x for x in rmse if np.isfinite(x)] + [1e-12]))
        unit = "K" if obs == "temperature" else "-"
        ax.set_xlabel(f"{_LABELS[obs].split(' [')[0]}: RMSE of the posterior median [{unit}]",
                      fontsize=7)
        ax.tick_params(axis="x", labelsize=7)
    fig.suptitle("fit per series (its curves: results/<case>/plots/predictive.png); beside each "
                 "bar the share of points inside the 5–95 % band of a new measurement; red: fewer "
                 "than a 90 % band lets pass", fontsize=8)


def plot_summary(posteriors: dict, predictives: dict, path, units: dict | None = None) -> Path:
    """One page across cases: neck-ratio and temperature predictives per case (above
    :data:`SUMMARY_MAX_CURVES` series, each series' RMSE and band coverage as a bar instead), and
    every posterior in physical units.

    Parameters
    ----------
    posteriors : dict
        ``{case: posterior_summary DataFrame}`` (needs parameter, lower, upper, scale, q05, q50,
        q95, best; ``unit`` where present labels the axes).
    predictives : dict
        ``{case: predictive DataFrame}``.
    units : dict, optional
        ``{parameter: unit}`` where the tables have no ``unit`` column (else the registry's).

    The lower panels show, one per parameter, each case's median and q05–q95 (x: the best
    sample) in the parameter's unit, on a log axis for log-scale parameters. The axis spans the
    intervals; a bound of the calibration box in view is drawn dashed, and the box is in the
    title: an interval reaching a dashed line is set by the box, not by the data.
    """
    cases = list(predictives)
    panels = [(case, obs, ds, gd) for case in cases
              for obs in ("neck_ratio", "temperature")
              for ds, gd in predictives[case][predictives[case]["observable"] == obs].groupby("dataset")]
    params = list(dict.fromkeys(p for t in posteriors.values() for p in t["parameter"]))
    ncol, pcol = 4, 6
    curves = len(panels) <= SUMMARY_MAX_CURVES
    if curves:
        nrow = max((len(panels) + ncol - 1) // ncol, 1)
        top_height = 2.9 * nrow + 0.5
    else:  # one row per series: bars instead of curves (each case's predictive.png has those)
        n_obs = max([sum(1 for _, o, _, _ in panels if o == obs) for obs in _LABELS] + [1])
        top_height = 0.22 * n_obs + 1.4
    prow = max((len(params) + pcol - 1) // pcol, 1)
    fig = plt.figure(figsize=(14, top_height + 2.4 * prow + 0.3), layout="constrained")
    top, bottom = fig.subfigures(2, 1, height_ratios=[top_height, 2.4 * prow + 0.3])
    if curves:
        gs = top.add_gridspec(nrow, ncol)
        axes = []
        for k, (case, obs, ds, gd) in enumerate(panels):
            ax = top.add_subplot(gs[k // ncol, k % ncol])
            _predictive_axes(ax, gd, obs, case if ds == case else f"{case}: {ds}")
            ax.tick_params(labelsize=7)
            axes.append(ax)
        _figure_legend(top, axes, where="outside lower center", fontsize=7)
    else:
        _fit_overview(top, panels)
    colours = {case: f"C{k % 10}" for k, case in enumerate(cases)}
    grid = bottom.subplots(prow, pcol, squeeze=False)
    for ax in grid.ravel()[len(params):]:
        ax.set_axis_off()
    for ax, name in zip(grid.ravel(), params):
        rows = [(k, case, posteriors[case][posteriors[case]["parameter"] == name].iloc[0])
                for k, case in enumerate(cases)
                if case in posteriors and (posteriors[case]["parameter"] == name).any()]
        log = rows[0][2]["scale"] == "log"
        for k, case, r in rows:
            ax.errorbar([k], [r["q50"]], yerr=[[r["q50"] - r["q05"]], [r["q95"] - r["q50"]]],
                        fmt="o", ms=3, capsize=2, color=colours[case])
            ax.plot([k], [r["best"]], "x", color="k", ms=4)
        if log:
            ax.set_yscale("log")
        lo = min(min(r["q05"], r["best"]) for _, _, r in rows)
        hi = max(max(r["q95"], r["best"]) for _, _, r in rows)
        if log and lo > 0:
            f = (hi / lo) ** 0.1 if hi > lo else 1.5
            view = (lo / f, hi * f)
        else:
            d = 0.1 * (hi - lo) if hi > lo else max(abs(hi), 1.0) * 0.05
            view = (lo - d, hi + d)
        ax.set_ylim(*view)
        box = (min(r["lower"] for _, _, r in rows), max(r["upper"] for _, _, r in rows))
        for b in box:
            if view[0] <= b <= view[1]:
                ax.axhline(b, color="0.4", ls="--", lw=0.8)
        unit = rows[0][2]["unit"] if "unit" in rows[0][2] else parameter_unit(name, units)
        fmt = "{:.2g}" if log else "{:.3g}"
        ax.set_title(f"{name} [{unit or '-'}]\nbox {fmt.format(box[0])} – {fmt.format(box[1])}",
                     fontsize=7)
        ax.set_xticks([k for k, _, _ in rows], [case for _, case, _ in rows], fontsize=6,
                      rotation=45, ha="right")
        ax.set_xlim(-0.6, len(cases) - 0.4)
        _parameter_axis(ax.yaxis, log, view)
        ax.tick_params(axis="y", labelsize=7)
    bottom.suptitle("posterior per parameter: median, 5–95 % (x: best sample); dashed: a bound "
                    "of the box", fontsize=8)
    return _save(fig, path)


def plot_parameters_vs_energy(table: pd.DataFrame, path) -> Path:
    """Every parameter's posterior against the laser energy E_in, one row of panels per material
    (the paper's Fig. 16), from :func:`sintercal.io.tables.parameters_vs_energy`: per-energy
    cases as medians with their 5-95 % intervals, a joint case's shared value as a band over the
    energies, a pooled case's new-pair range hatched. Physical units; a log axis where an
    interval spans more than a factor of 30."""
    materials = [m for m in dict.fromkeys(table["material"])
                 if (table[(table["material"] == m) & (table["kind"] == "per_energy")]["energy_uJ"] > 0).any()]
    params = {m: list(dict.fromkeys(table[(table["material"] == m) & (table["kind"] == "per_energy")]["parameter"]))
              for m in materials}
    ncol = max([len(p) for p in params.values()] + [1])
    fig, axes = plt.subplots(max(len(materials), 1), ncol, figsize=(2.6 * ncol, 2.6 * max(len(materials), 1) + 0.6),
                             squeeze=False, layout="constrained")
    for ax in axes.ravel():
        ax.set_visible(False)
    for i, material in enumerate(materials):
        mine = table[table["material"] == material]
        energies = mine.loc[mine["kind"] == "per_energy", "energy_uJ"]
        lo, hi = float(energies.min()), float(energies.max())
        pad = max(0.08 * (hi - lo), 0.1 * hi)
        for j, name in enumerate(params[material]):
            ax = axes[i, j]
            ax.set_visible(True)
            g = mine[mine["parameter"] == name]
            per = g[g["kind"] == "per_energy"]
            ax.errorbar(per["energy_uJ"], per["q50"], yerr=[per["q50"] - per["q05"], per["q95"] - per["q50"]],
                        fmt="o", color="C0", capsize=3, label="one energy per case")
            for k, row in enumerate(g[g["kind"] == "shared"].itertuples()):
                ax.axhspan(row.q05, row.q95, color=f"C{k + 1}", alpha=0.25, label=f"{row.case} (shared)")
                ax.axhline(row.q50, color=f"C{k + 1}", lw=1)
            for row in g[g["kind"] == "population"].itertuples():
                ax.axhspan(row.q05, row.q95, facecolor="none", edgecolor="0.3", hatch="//", lw=0,
                           label=f"{row.case}: a new pair (90 %)")
            values = g[["q05", "q95"]].to_numpy(float)
            log = bool(np.all(values > 0) and values.max() / values.min() > FEW_DECADES)
            if log:
                ax.set_yscale("log")
            _parameter_axis(ax.yaxis, log, ax.get_ylim())  # short labels, no offset text on the title
            ax.set_xlim(lo - pad, hi + pad)
            ax.xaxis.set_major_locator(ticker.MaxNLocator(4))
            unit = g["unit"].iloc[0]
            ax.set_xlabel("E_in [µJ]", fontsize=8)
            ax.set_title(f"{material}: {name}" + (f" [{unit}]" if unit not in ("", "-") else ""), fontsize=8)
            ax.tick_params(labelsize=7)
    handles, labels = {}, []
    for ax in axes.ravel():
        for h, lab in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(lab, h)
    if handles:
        fig.legend(list(handles.values()), list(handles), loc="outside lower center", ncol=3, fontsize=8)
    fig.suptitle("Posterior medians and 5–95 % intervals against the laser energy")
    return _save(fig, path)


def plot_predictions(table: pd.DataFrame, path, title: str = "") -> Path:
    """Predicted curves of pairs never measured (:func:`sintercal.predictive.prediction_table`): per
    observable, each pair's median with the band of the model (parameters and population) and
    the wider band of a new measurement."""
    observables = list(dict.fromkeys(table["observable"]))
    fig, axes = plt.subplots(1, len(observables), figsize=(max(5.5 * len(observables), 8.0), 4.4),
                             squeeze=False, layout="constrained")
    for ax, obs in zip(axes[0], observables):
        for k, (name, g) in enumerate(table[table["observable"] == obs].groupby("dataset", sort=False)):
            t = g["time_s"].to_numpy(float)
            colour = f"C{k}"
            ax.fill_between(t, g["q05_measured"], g["q95_measured"], color=colour, alpha=0.12, lw=0)
            ax.fill_between(t, g["q05"], g["q95"], color=colour, alpha=0.35, lw=0)
            ax.plot(t, g["q50"], color=colour, lw=1.5, label=name)
        if needs_log_time(t, g["q50"].to_numpy(float)):
            _log_time_axis(ax, float(t[t > 0].min()), float(t.max()))
        ax.set(xlabel="time [s]", ylabel=_LABELS.get(obs, obs))
    handles, labels = axes[0][0].get_legend_handles_labels()
    from matplotlib.patches import Patch

    # one pair: the swatches take its colour, as drawn; several: a neutral shade stands for each
    # pair's own colour
    swatch = "C0" if table["dataset"].nunique() == 1 else "0.5"
    handles += [Patch(color=swatch, alpha=0.35), Patch(color=swatch, alpha=0.12)]
    labels += ["model 5–95 % (parameters, spread between pairs)", "a new measurement 5–95 %"]
    fig.legend(handles, labels, loc="outside lower center", ncol=2 if len(observables) == 1 else 3, fontsize=8)
    fig.suptitle(title)
    return _save(fig, path)
