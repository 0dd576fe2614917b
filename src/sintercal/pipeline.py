"""The pipeline's jobs as functions of paths (what ``workflow/scripts`` call; no logic lives there).

Locally one job per case runs the whole filter in one process (:func:`calibrate_case`), resuming
from its store (one atomically replaced file per iteration) after a kill. On a cluster the same
steps run as separate jobs: :func:`propose_step` draws an iteration's samples,
:func:`simulate_step` runs one batch of them, :func:`analyse_step` weights the iteration; the
workflow chains them with a checkpoint until the run converges. Both paths call the same filter
functions with the same seeds, so their tables agree bit for bit; :func:`write_case_outputs`
writes them from the store either way.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import os
import sys
from pathlib import Path

import numpy as np

log = logging.getLogger("sintercal.pipeline")


# ------------------------------------------------------------------------------------ job set-up

def _limit_numba_threads(threads: int) -> None:
    """At most ``threads`` numba workers. numba sizes its pool from ``NUMBA_NUM_THREADS`` when it
    is first imported, so a job that has not imported it yet is limited through that variable and
    pays nothing for numba unless it runs a kernel (figures, summaries)."""
    want = max(1, int(threads))
    numba = sys.modules.get("numba")
    if numba is not None:
        numba.set_num_threads(min(want, numba.config.NUMBA_NUM_THREADS))
        return
    available = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    user = os.environ.get("NUMBA_NUM_THREADS", "").strip()
    ceiling = int(user) if user.isdigit() and int(user) > 0 else (available or 1)
    os.environ["NUMBA_NUM_THREADS"] = str(min(want, ceiling))


def start_job(log_path=None, threads: int = 1, console_level=logging.INFO) -> logging.Logger:
    """Logging (INFO) to ``log_path`` and, from ``console_level`` up, to stderr (what Snakemake
    shows on the terminal); warnings captured, uncaught errors logged, BLAS pinned to one thread
    and numba to ``threads``."""
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)
    console = logging.StreamHandler(sys.stderr)
    console.setLevel(console_level)
    handlers = [console]
    if log_path:
        os.makedirs(os.path.dirname(os.path.abspath(log_path)), exist_ok=True)
        handlers.append(logging.FileHandler(log_path, mode="w"))
    logging.basicConfig(level=logging.INFO, handlers=handlers, force=True,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    logging.captureWarnings(True)
    _limit_numba_threads(threads)

    def _log_uncaught(kind, value, tb):  # the traceback also lands in the job's log file
        log.critical("job failed: %s: %s", kind.__name__, value, exc_info=(kind, value, tb))

    sys.excepthook = _log_uncaught
    return log


class ConsoleProgress:
    """One short line per analysed iteration on stderr: beta, ESS, wall time and an estimate of
    the time left, e.g. ``ps_e19 iteration 3 of at most 50: beta 0.333, ESS 0.300, pooled ESS
    2/200; 1.2 s, 4.1 s so far; ETA ~6 s (~5 more iterations)``.

    A line follows the previous one by at least ``min_interval_s`` (a run of fast iterations
    shows every few, so parallel cases do not flood the terminal); the first and the last line
    of a run are always written.

    Parameters
    ----------
    case : str
        Name at the head of each line.
    settings : FilterSettings
        The run's settings (likelihood, posterior ESS floor).
    max_iterations : int
        The run's cap on iterations.
    stream : file, optional
        Where the lines go (default ``sys.stderr``).
    min_interval_s : float
        Least time between two lines.
    clock : callable, optional
        Seconds of a monotonic clock (default :func:`time.monotonic`).
    """

    def __init__(self, case, settings, max_iterations, stream=None, min_interval_s=2.0, clock=None):
        import time

        self.case, self.settings, self.cap = case, settings, int(max_iterations)
        self.stream, self.min_interval_s = stream, float(min_interval_s)
        self._clock = clock or time.monotonic
        self._start, self._last, self._walls, self._at_one = self._clock(), None, [], []
        self._first = None  # (iteration, log beta) of the first line

    def remaining(self, record) -> int:
        """Estimated iterations after ``record``: exact for grainlearning; for bayesian, beta's
        geometric rise extrapolated to 1, then the pooled ESS's growth per iteration at beta = 1
        extrapolated to the floor; at most the cap."""
        import math

        left = self.cap - record.iteration - 1
        if self.settings.likelihood != "bayesian":
            return left
        if record.converged:
            return 0
        beta, pooled = record.beta, record.ess_pooled or 0.0
        if beta is None or not np.isfinite(beta) or beta <= 0:
            return left  # beta still at 0 (the prior): nothing to extrapolate yet
        if beta < 1:
            self._first = self._first or (record.iteration, math.log(beta))
            rise = (math.log(beta) - self._first[1]) / max(1, record.iteration - self._first[0])
            more = math.ceil(-math.log(beta) / rise) if rise > 0 else left
            return min(left, more + 1)  # + at least one iteration at beta = 1
        self._at_one.append(pooled)
        gain = (self._at_one[-1] - self._at_one[0]) / max(1, len(self._at_one) - 1)
        if len(self._at_one) < 2 or gain <= 0:
            return left
        return min(left, math.ceil((self.settings.posterior_ess - pooled) / gain))

    def __call__(self, record, wall_s) -> str | None:
        """Write the line of an analysed iteration (or skip it, see the class); returns it."""
        now = self._clock()
        self._walls.append(float(wall_s))
        more = self.remaining(record)
        final = more == 0
        if self._last is not None and not final and now - self._last < self.min_interval_s:
            return None
        self._last = now
        head = f"{self.case} iteration {record.iteration} of at most {self.cap}: "
        if record.beta is not None and np.isfinite(record.beta):
            state = (f"beta {record.beta:.3g}, ESS {record.ess:.3f}, pooled ESS "
                     f"{record.ess_pooled or 0:.0f}/{self.settings.posterior_ess:.0f}")
        else:
            state = f"sigma {record.sigma:.4g}, ESS {record.ess:.3f}"
        if final:
            eta = "converged" if record.converged else "stopped: iterations cap reached"
        else:
            eta = (f"ETA ~{more * float(np.mean(self._walls)):.0f} s (~{more} more iteration"
                   f"{'s' if more > 1 else ''})")
        line = f"{head}{state}; {wall_s:.1f} s, {now - self._start:.1f} s so far; {eta}"
        print(line, file=self.stream or sys.stderr, flush=True)
        return line


# ------------------------------------------------------------------------------------ problem

def _problem(case_path, filter_cfg):
    from sintercal.config import load_case
    from sintercal.problem import observations_from_case, settings_from_config, space_from_case

    case = load_case(case_path)
    return (case, space_from_case(case), observations_from_case(case),
            settings_from_config(filter_cfg, case))


#: keys of a loaded case that name where it came from, not what it computes (a moved project, an
#: edited comment or description keeps its store)
#: case keys that change no calibration's physics: provenance, the pairs to predict after it, and
#: the case's filter settings (keyed with the settings, run_metadata)
_PROVENANCE_KEYS = frozenset({"source_file", "source_files", "source_dir", "description", "sources",
                              "initial_neck_note", "predict", "filter"})


def _canonical(value):
    """``value`` as JSON-able data without provenance (and without the pairs to predict, which
    change no calibration): arrays as lists, absolute paths (data files resolved by the loader;
    their values are in the observations) dropped."""
    if isinstance(value, dict):
        return {str(k): _canonical(v) for k, v in value.items()
                if k not in _PROVENANCE_KEYS and not (isinstance(v, str) and os.path.isabs(v))}
    if isinstance(value, (list, tuple)):
        return [_canonical(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value


def physics_metadata(case, absorption, temperature_mode) -> dict:
    """What a case's simulations depend on beyond the filter's own settings: the resolved case
    (scene, fixed values, contact law, integration, the material file's values), how the pair
    temperature is observed, the absorption table the engine interpolates, and the code that
    simulates and analyses (:func:`sintercal.sources.numerics_key`: a store written by other
    engine, scene, case-model or filter code is never resumed, so a rerun after an edit of the
    library, or an upgrade, recomputes instead of reusing stale iterations).

    Parameters
    ----------
    case : Case
        A loaded case (:func:`sintercal.config.load_case`); its :meth:`~sintercal.config.Case.to_mapping`
        is hashed.
    absorption : path or None
        The material's ``absorption_fit.h5``; only its table counts, and only for a case whose
        laser takes the traced absorption.
    temperature_mode : str
        The workflow's ``temperature_observable``.
    """
    from sintercal.io.absorption import engine_absorption
    from sintercal.sources import numerics_key

    table = engine_absorption(case, absorption) if absorption is not None else None
    digest = None
    if table is not None:
        h = hashlib.sha256()
        for part in table:
            h.update(np.ascontiguousarray(part, dtype=float).tobytes())
        digest = h.hexdigest()
    return {"case": json.dumps(_canonical(case.to_mapping()), sort_keys=True),
            "temperature_observable": str(temperature_mode), "absorption_table": digest,
            "numerics_code": numerics_key()}


def run_key(space, observations, settings, root_seed, physics=None) -> str:
    """Short hash of everything a run's results depend on: the filter's metadata
    (:func:`sintercal.calibration.store.run_metadata`: settings, parameter space, data, noise
    models, seed) and ``physics`` (:func:`physics_metadata`). One store per key, so that a changed
    setting or model starts a new store instead of reusing or mixing runs."""
    meta = _store_metadata(space, observations, settings, root_seed, physics)
    return hashlib.sha256(json.dumps(meta, sort_keys=True).encode()).hexdigest()[:12]


def _store_metadata(space, observations, settings, root_seed, physics=None) -> dict:
    from sintercal.calibration.store import run_metadata

    meta = run_metadata(space, observations, settings, root_seed)
    if physics is not None:
        meta["physics"] = json.dumps(physics, sort_keys=True)
    return meta


def store_path(store_root, space, observations, settings, root_seed, physics=None) -> Path:
    return Path(store_root) / run_key(space, observations, settings, root_seed, physics)


def _flat(value, prefix=""):
    """Leaves of nested JSON data as ``{"a.b.0": leaf}`` (for naming what changed)."""
    if isinstance(value, str) and value[:1] in "{[":
        try:
            value = json.loads(value)
        except ValueError:
            pass
    if isinstance(value, dict):
        return {k: v for key, sub in value.items() for k, v in _flat(sub, f"{prefix}{key}.").items()}
    if isinstance(value, list) and value and isinstance(value[0], (dict, list)):
        return {k: v for i, sub in enumerate(value) for k, v in _flat(sub, f"{prefix}{i}.").items()}
    return {prefix.rstrip("."): value}


def _changed_keys(old: dict, new: dict, most: int = 6) -> str:
    """The keys in which two stores' metadata differ, for the log line of a new store."""
    a, b = _flat({k: old.get(k) for k in new}), _flat(new)
    keys = sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))
    return ", ".join(keys[:most]) + (f" and {len(keys) - most} more" if len(keys) > most else "")


def open_store(store_root, space, observations, settings, root_seed, physics):
    """The :class:`~sintercal.calibration.DirectoryStore` of this run's key, its metadata written.

    A store of another key under ``store_root`` (a run before a change of the case, the material,
    the absorption table, the workflow settings or the seed) is left where it is, never read; the
    log says which of them was newest and what differs, so that a rerun that starts from scratch
    says why.
    """
    from sintercal.calibration import DirectoryStore

    meta = _store_metadata(space, observations, settings, root_seed, physics)
    store = DirectoryStore(store_path(store_root, space, observations, settings, root_seed, physics))
    if store.exists():
        old = store.read_metadata()
        if old.get("physics") != meta["physics"]:  # a store of this key from another model
            from sintercal.errors import ConfigError

            raise ConfigError("store was written for other physics than its key says; delete it",
                              file=str(store.metadata_path), key="physics")
        return store
    others = sorted((p for p in Path(store_root).glob("*/run.h5") if p.parent != store.path),
                    key=lambda p: p.stat().st_mtime)
    if others:
        stale = DirectoryStore(others[-1].parent)
        try:
            why = _changed_keys(stale.read_metadata(), meta) or "the store layout"
        except OSError as exc:
            why = f"unreadable ({exc})"
        log.info("%s: new store %s; the stored run %s (%d other store(s) kept, not read) differs "
                 "in: %s", Path(store_root).parent.name, store.path.name, stale.path.name,
                 len(others), why)
    store.write_metadata(meta)
    return store


def calibrate_case(case_path, absorption_path, filter_cfg, max_iterations, root_seed, store_root,
                   temperature_mode="mean"):
    """Run (or resume) the filter of one case in this process; returns ``(case, space,
    observations, settings, store)``. The store's key covers the physics too
    (:func:`physics_metadata`), so a changed case, material or absorption table never resumes
    the run of the old one."""
    import time

    from sintercal.calibration import IterativeFilter, iteration_line
    from sintercal.io.batch import write_batch
    from sintercal.scenes import build_model

    case, space, obs, settings = _problem(case_path, filter_cfg)
    store = open_store(store_root, space, obs, settings, root_seed,
                       physics_metadata(case, absorption_path, temperature_mode))
    model = build_model(case, absorption_path, temperature_mode)
    t_start = time.perf_counter()
    console = ConsoleProgress(case.name, settings, max_iterations)

    def diagnostics(record, runs):
        write_batch(store.path / f"dem_{record.iteration:03d}.h5", case=case.name,
                    iteration=record.iteration, batch=0, rows=slice(0, record.n_samples),
                    samples=record.samples, names=space.names, units=space.units, runs=runs,
                    temperature_mode=temperature_mode, curves=False)

    def progress(record, wall_s):
        log.info("%s iteration %d: %s; %.1f s", case.name, record.iteration,
                 iteration_line(record), wall_s)
        console(record, wall_s)
        if model.last_runs is not None:  # the engine's per-sample diagnostics beside the store
            diagnostics(record, model.last_runs)
            model.last_runs = None

    records = IterativeFilter(space, obs, settings, seed=root_seed).run(model, max_iterations, store,
                                                                        progress=progress)
    for record in records:  # a diagnostics write that failed (a full disk): rerun those samples
        if record.analysed and not (store.path / f"dem_{record.iteration:03d}.h5").is_file():
            diagnostics(record, model.runs(record.samples))
            log.info("%s: engine diagnostics of iteration %d were missing; regenerated (same samples, "
                     "same statuses)", case.name, record.iteration)
    log.info("%s: filter finished in %.1f s", case.name, time.perf_counter() - t_start)
    return case, space, obs, settings, store


# ---------------------------------------------------------------------- cluster steps

def propose_step(case_path, filter_cfg, root_seed, analysed_paths, out_path):
    """Iteration 0's design (no ``analysed_paths``) or iteration i's draws from the mixture
    fitted to analysed iteration i-1 (with 0..i-2 as its history)."""
    from sintercal.calibration import propose, read_records, start, write_record

    case, space, obs, settings = _problem(case_path, filter_cfg)
    analysed = read_records(list(analysed_paths)) if analysed_paths else []
    record = (propose(space, settings, analysed[-1], analysed[:-1], root_seed) if analysed
              else start(space, settings, root_seed))
    _atomic_record(out_path, record, space)
    log.info("%s iteration %d: %d samples proposed", case.name, record.iteration,
             record.n_samples)


def simulate_step(case_path, samples_path, absorption_path, rows, batch, temperature_mode,
                  out_path):
    """Simulate rows ``[start, stop)`` of an iteration's samples into one batch file."""
    from sintercal.config import load_case
    from sintercal.io.batch import read_samples, write_batch
    from sintercal.scenes import build_model

    case = load_case(case_path)
    iteration, samples = read_samples(samples_path)
    start, stop = rows
    model = build_model(case, absorption_path, temperature_mode)
    runs = model.runs(samples[start:stop])
    write_batch(out_path, case=case.name, iteration=iteration, batch=int(batch),
                rows=slice(start, stop), samples=samples[start:stop],
                names=[p.name for p in case.parameters],
                units=[p.unit for p in case.parameters], runs=runs,
                temperature_mode=temperature_mode)
    log.info("%s iteration %d rows %d-%d simulated", case.name, iteration, start, stop - 1)


def analyse_step(case_path, filter_cfg, samples_path, batch_paths, history_paths, out_path):
    """Gather an iteration's batches and weight it against the analysed iterations before it."""
    from sintercal.calibration import analyse, iteration_line, read_records
    from sintercal.calibration.posterior import ProposalDensities
    from sintercal.io.batch import read_batches
    from sintercal.problem import to_simulations

    case, space, obs, settings = _problem(case_path, filter_cfg)
    (record,) = read_records(samples_path)
    samples, runs = read_batches(batch_paths)
    if not np.array_equal(samples, record.samples):
        raise ValueError(f"{batch_paths[0]}: batch parameters differ from {samples_path}")
    record.simulations = to_simulations(case, runs)
    history = read_records(list(history_paths)) if history_paths else []
    # the proposals' densities at the earlier samples, as the earlier jobs stored them: this job
    # evaluates the new block and the new proposal only (the same values, bit for bit)
    densities = ProposalDensities.from_history(space, history)
    done = analyse(space, obs, settings, record, history=history, densities=densities)
    done.densities = densities.increment(done.iteration, done.n_samples)
    _atomic_record(out_path, done, space)
    log.info("%s iteration %d: %s", case.name, done.iteration, iteration_line(done))


def is_final(analysed_path, likelihood: str, max_iterations: int) -> bool:
    """Whether the run ends with this analysed iteration (converged, or the last allowed)."""
    from sintercal.calibration import read_records

    (rec,) = read_records(analysed_path)
    return (likelihood == "bayesian" and bool(rec.converged)) or rec.iteration + 1 >= max_iterations


def store_from_steps(case_path, filter_cfg, root_seed, analysed_paths, store_root,
                     absorption_path=None, temperature_mode="mean"):
    """The cluster path's analysed iterations as the local path's store (same files, same key)."""
    from sintercal.calibration import read_records

    case, space, obs, settings = _problem(case_path, filter_cfg)
    store = open_store(store_root, space, obs, settings, root_seed,
                       physics_metadata(case, absorption_path, temperature_mode))
    for rec in read_records(list(analysed_paths)):
        store.write(dataclasses.replace(rec, densities=None), space)  # the local store keeps none
    return case, space, obs, settings, store


def _atomic_record(path, record, space):
    from sintercal.atomic import write_atomically
    from sintercal.calibration import write_record

    write_atomically(path, lambda tmp: write_record(tmp, record, space))


# ---------------------------------------------------------------------- outputs

def write_case_outputs(case, space, obs, settings, store, out, *, workflow_config, seed,
                       root_seed, raytrace_path, absorption_path, table_points, max_iterations=None):
    """Every per-case table from the store (:func:`sintercal.outputs.case_results`, then one
    writer per file): ``out`` maps ``h5, iterations, posterior, predictive, samples, rmse,
    correlation, evidence, energy, netcdf`` to paths; ``max_iterations`` the run's cap (the
    tables of its first iterations where a longer run extended the store). The figures are the
    plot rules' job."""
    from sintercal.outputs import case_results, write_case_tables
    from sintercal.scenes import build_model

    model = build_model(case, absorption_path, workflow_config.get("temperature_observable", "mean"))
    results = case_results(store, (case, space, obs, settings), model=model, root_seed=root_seed,
                           raytrace_path=raytrace_path, absorption_path=absorption_path,
                           table_points=table_points, max_iterations=max_iterations)
    write_case_tables(results, out, workflow_config=workflow_config, seed=seed, root_seed=root_seed,
                      raytrace_path=raytrace_path)
    return results


# ---------------------------------------------------------------------- hold-out, comparison

def posterior_samples(case_path, samples_csv) -> tuple:
    """``(case, theta[N, p], weights[N], log_likelihood[N])``: a loaded case and the pooled
    posterior samples of its ``samples.csv`` (columns in the case's parameter order, SI)."""
    from sintercal.calibration import column_name
    from sintercal.config import load_case
    from sintercal.io.tables import read_csv

    case = load_case(case_path)
    samples = read_csv(samples_csv)
    theta = samples[[column_name(p.name, p.unit) for p in case.parameters]].to_numpy(float)
    return (case, theta, samples["weight"].to_numpy(float),
            samples["log_likelihood"].to_numpy(float))


def predict_holdout(case_path, samples_csv, absorption_path, out_csv, temperature_mode="mean",
                    seed=0):
    """``results/{case}/holdout.csv``: the held-out experiment of a case predicted from the pooled
    posterior samples of its ``samples.csv`` (its figure: rule ``plot_holdout``)."""
    from sintercal.calibration.naming import series_name
    from sintercal.comparison import inside_90
    from sintercal.io.tables import write_csv
    from sintercal.predictive import MISS_QUANTILE_WARN, bands_too_narrow, case_rmse_table, holdout_table

    case, theta, weights, log_likelihood = posterior_samples(case_path, samples_csv)
    table = holdout_table(case, theta, weights, log_likelihood, absorption_path, temperature_mode,
                          seed=seed)
    table["series"] = table["series"].map(series_name)  # the unit is in its own column
    write_csv(table, out_csv)
    for row in case_rmse_table(table).itertuples():
        series = table[table["series"] == row.series]
        measured = inside_90(series, row.observable, ("q05_measured", "q95_measured"))
        log.info("%s: held-out %s %s predicted with RMSE %.4g %s (posterior median); of its %d "
                 "points %.0f %% inside the 90 %% band of a measurement, %.0f %% inside the "
                 "parameters' band (%d distinct posterior draws)", case.name, row.series,
                 row.observable, row.rmse_q50, row.unit, row.n_points, 100 * measured,
                 100 * row.inside_90, table["n_draws"].iloc[0])
    for series, quantile in bands_too_narrow(table).items():
        log.warning("%s: held-out %s misses by more than %.1f %% of its band's own draws of a new "
                    "measurement do (rmse_quantile %.3f): the band is too narrow for this miss, a "
                    "misfit the noise model does not carry", case.name, series,
                    100 * (1.0 - MISS_QUANTILE_WARN), quantile)
    return table


def predict_new_pairs(case_path, samples_csv, absorption_path, out_csv, temperature_mode="mean",
                      seed=0):
    """``results/{case}/predictions.csv``: the case's pairs never measured (``predict:``)
    predicted from the pooled posterior samples of its ``samples.csv`` (its figure: rule
    ``plot_predictions``)."""
    from sintercal.io.tables import write_csv
    from sintercal.predictive import prediction_table

    case, theta, weights, log_likelihood = posterior_samples(case_path, samples_csv)
    table = prediction_table(case, theta, weights, log_likelihood, absorption_path, temperature_mode,
                             seed=seed)
    write_csv(table, out_csv)
    for (name, observable), g in table.groupby(["dataset", "observable"], sort=False):
        last = g.iloc[-1]
        log.info("%s: predicted %s %s at %.4g s: median %.4g %s, model band [%.4g, %.4g], a new "
                 "measurement [%.4g, %.4g] (%d posterior draws)", case.name, name, observable,
                 last.time_s, last.q50, last.unit, last.q05, last.q95, last.q05_measured,
                 last.q95_measured, last.n_draws)
    return table


def write_model_comparison(case_paths, evidence_paths, predictive_paths, holdout_paths, out_csv):
    """``results/model_comparison.csv`` of the run's cases (:mod:`sintercal.comparison`)."""
    from sintercal.comparison import model_comparison_table
    from sintercal.config import load_case
    from sintercal.io.tables import read_csv, write_csv

    cases = {c.name: c for c in map(load_case, case_paths)}
    by_case = lambda paths: {Path(p).parent.name: read_csv(p) for p in paths}  # noqa: E731
    table = model_comparison_table(cases, by_case(evidence_paths), by_case(predictive_paths),
                                   by_case(holdout_paths))
    write_csv(table, out_csv)
    for row in table.itertuples():
        log.info("%s (%s, %d parameters): log Z %.2f +- %.2f, neck RMSE %.4f, temperature RMSE "
                 "%.3g K, hold-out neck RMSE %.4g", row.case, row.model, row.n_parameters,
                 row.log_evidence, row.mc_error, row.neck_rmse, row.temperature_rmse_K,
                 row.holdout_rmse)
    return table
