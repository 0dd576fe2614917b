"""Batched simulation of the sintering pair: N parameter sets in, arrays out."""

from __future__ import annotations

import logging

import numpy as np

from ..errors import SintercalError
from . import layout as L
from . import quasistatic as QS
from .integrator import run_batch
from .quasistatic import run_batch_qs
from .result import SimulationResult
from .scene import PairScene

log = logging.getLogger(__name__)

#: pair models of ``integration.fidelity`` (docs/engine.md, "Fidelity")
FIDELITIES = ("auto", "dynamic", "quasistatic")
#: hand-overs tried per sample under ``auto`` before it runs dynamic throughout
MAX_HANDOVERS = 3


def simulate(scene: PairScene, values: dict | None = None, n: int | None = None, *,
             law: str | None = None, dt: float | None = None, fidelity: str | None = None) -> SimulationResult:
    """Run N pairs of one scene.

    Parameters
    ----------
    scene : PairScene
        From :func:`sintercal.engine.build_scene`.
    values : dict, optional
        Model-parameter name -> scalar or array[N] (SI); others take the scene's base values.
    n : int, optional
        Number of samples when every value is a scalar.
    law : str, optional
        Override the case's contact law (``mercurydpm``, ``mercurydpm_stable``, ``paper``, ``kinetic``).
    dt : float, optional
        Override the time step [s] of the dynamic model (output steps are rescaled to the same
        times; for convergence checks).
    fidelity : str, optional
        Override the case's ``integration.fidelity``: ``dynamic`` (inertia and damping, velocity
        Verlet), ``quasistatic`` (overdamped pair, adaptive; warns where its criterion fails) or
        ``auto`` (per sample: quasi-static where the criterion allows, otherwise dynamic until the
        last violation has decayed and quasi-static after it; dynamic for the parity law). The
        ``kinetic`` law has no inertia and ignores it.
    """
    law = law or scene.law
    if law == "kinetic":
        from .kinetic import simulate_kinetic

        return simulate_kinetic(_with_dt(scene, dt), values, n)
    if law not in L.LAWS:
        raise SintercalError(f"unknown contact law {law!r}; known: {sorted(L.LAWS)}")
    fidelity = fidelity or scene.fidelity
    if fidelity not in FIDELITIES:
        raise SintercalError(f"unknown fidelity {fidelity!r}; known: {list(FIDELITIES)}")
    scene = _with_dt(scene, dt)
    P = scene.matrix(values, n)
    if fidelity == "auto" and law == "mercurydpm":
        log.info("case %s: fidelity auto -> dynamic (the mercurydpm law is the operation-for-operation parity "
                 "mode)", scene.case_name)
        fidelity = "dynamic"
    if law == "mercurydpm" and fidelity == "dynamic" and scene.heat and scene.laser_energy_J > 0:
        log.warning("case %s: the explicit mercurydpm delta_p update is stiff at large C1 and is not converged "
                    "at dt = t_c/50 (docs/model.md section 6); use mercurydpm_stable or paper for calibration",
                    scene.case_name)
    runner = _Runner(scene, P, law)
    if fidelity == "dynamic":
        out = runner.dynamic(np.full(len(P), scene.n_steps))
    elif fidelity == "quasistatic":
        out = runner.quasistatic()
        bad = np.flatnonzero(out["lag"] > runner.max_lag)
        if bad.size:
            log.warning("case %s: forced quasi-static model outside its validity for %d of %d samples "
                        "(lag number up to %.3g > max_lag %.3g; expect |delta a/R| of that order): use "
                        "fidelity auto or dynamic", scene.case_name, bad.size, len(P),
                        float(np.nanmax(out["lag"])), runner.max_lag)
    else:
        out = runner.auto()
    rows, status = out["rows"], out["status"]
    # centres that crossed (overlap beyond the diameter) are no pair any more: fail, never return them
    crossed = np.any(rows[..., L.ROW_OVERLAP] >= 2.0 * scene.radius, axis=1) & (status == L.STATUS_OK)
    status[crossed] = L.STATUS_CROSSED
    failed = np.flatnonzero(status)
    if failed.size:
        first = int(status[failed[0]])
        log.warning("case %s: %d of %d samples failed (first: sample %d, status %d: %s); their rows are NaN",
                    scene.case_name, failed.size, len(P), failed[0], first, L.STATUS_NAMES[first])
        regime = rows[failed, :, L.ROW_REGIME]
        rows[failed] = np.nan
        rows[failed, :, L.ROW_REGIME] = regime

    def column(c):
        return np.ascontiguousarray(rows[..., c])

    return SimulationResult(
        times_s=scene.times_s, neck_ratio=column(L.ROW_NECK),
        temperature_K=np.stack([rows[..., L.ROW_T1], rows[..., L.ROW_T2]], axis=1),
        overlap_m=column(L.ROW_OVERLAP), plastic_overlap_m=column(L.ROW_PLASTIC),
        regime=rows[..., L.ROW_REGIME].astype(np.int8),
        ledger_J=column(slice(L.ROW_LEDGER, L.ROW_LEDGER + L.N_LEDGER)), status=status, dt=scene.dt,
        n_steps=scene.n_steps, law=law, fidelity=fidelity, handover_s=out["handover"], lag=out["lag"],
        qs_steps=out["qs_steps"])


def _allocate_rows(n: int, k: int) -> np.ndarray:
    """Output rows of both kernels: NaN until written, regime 0 (no contact)."""
    rows = np.full((n, k, L.N_ROW), np.nan)
    rows[..., L.ROW_REGIME] = L.REGIME_NONE
    return rows


def _with_dt(scene: PairScene, dt: float | None) -> PairScene:
    """The scene with time step ``dt`` [s]; output steps rescaled to the same times."""
    if dt is None or dt == scene.dt:
        return scene
    from dataclasses import replace

    from .scene import step_count

    ratio = scene.dt / dt
    out_steps = np.rint(scene.out_steps * ratio).astype(np.int64)
    return replace(scene, dt=float(dt), n_steps=max(step_count(scene.end_time_s, dt), int(out_steps[-1])),
                   out_steps=out_steps)


class _Runner:
    """The two kernels on one parameter matrix, and the per-sample hand-over between them."""

    _KEYS = ("rows", "status", "handover", "lag", "qs_steps")  # per-sample results of both kernels

    def __init__(self, scene: PairScene, P: np.ndarray, law: str):
        self.scene, self.P, self.law = scene, P, L.LAWS[law]
        qs = scene.quasistatic
        self.rtol, self.max_lag, self.max_steps = float(qs["rtol"]), float(qs["max_lag"]), int(qs["max_steps"])
        r0, dr, e1, e2 = scene.absorption
        self.table = (float(r0), float(dr), np.ascontiguousarray(e1, dtype=float),
                      np.ascontiguousarray(e2, dtype=float))

    def dynamic(self, n_steps: np.ndarray, rows=None) -> dict:
        P = self.P if rows is None else self.P[rows]
        n, k = len(P), len(self.scene.out_steps)
        out = {"rows": _allocate_rows(n, k), "status": np.zeros(n, dtype=np.int64),
               "final": np.full((n, L.N_FINAL), np.nan)}
        run_batch(P, self.law, self.scene.dt, np.asarray(n_steps, dtype=np.int64), self.scene.out_steps,
                  self.table, out["rows"], out["final"], out["status"])
        out["handover"] = np.full(n, np.inf)  # never handed over: dynamic throughout
        out["lag"] = np.full(n, np.nan)
        out["qs_steps"] = np.zeros(n, dtype=np.int64)
        return out

    def quasistatic(self, rows=None, t_start=None, y_start=None) -> dict:
        P = self.P if rows is None else self.P[rows]
        n, k = len(P), len(self.scene.times_s)
        t_start = np.zeros(n) if t_start is None else t_start
        if y_start is None:
            y_start = np.full((n, QS.N_STATE), np.nan)
        out = {"rows": _allocate_rows(n, k), "status": np.zeros(n, dtype=np.int64)}
        stats = np.full((n, QS.N_STATS), np.nan)
        lag = np.zeros((n, k, QS.N_LAG))
        run_batch_qs(P, self.law, self.scene.times_s, t_start, y_start, self.rtol, self.max_steps, self.table,
                     out["rows"], out["status"], stats, lag)
        out["lag"] = stats[:, QS.STAT_LAG]
        out["lag_inst"], out["lag_acc"] = lag[..., QS.LAG_INSTANT], lag[..., QS.LAG_DRIFT]
        out["qs_steps"] = np.nan_to_num(stats[:, QS.STAT_STEPS]).astype(np.int64)
        out["handover"] = t_start.copy()
        return out

    def auto(self) -> dict:
        scene, P = self.scene, self.P
        out = self.quasistatic()
        need = np.flatnonzero((out["lag"] > self.max_lag) | (out["status"] != L.STATUS_OK) | ~np.isfinite(out["lag"]))
        # each sample that violates the criterion runs dynamic until the rest of its run satisfies it
        # (and the ringing of the last violation has decayed), then quasi-static; a tail that
        # violates it again moves the hand-over on (at most MAX_HANDOVERS tries, then dynamic throughout)
        t_handover = self._handover_times(need, out["lag_inst"][need], out["lag_acc"][need], out["status"][need])
        for attempt in range(MAX_HANDOVERS + 1):
            if not need.size:
                break
            if attempt == MAX_HANDOVERS:
                t_handover[:] = np.inf
            n_h = np.minimum(np.ceil(t_handover / scene.dt), scene.n_steps).astype(np.int64)
            dyn = self.dynamic(n_h, rows=need)
            whole = n_h >= scene.n_steps
            for key in self._KEYS:
                out[key][need[whole]] = dyn[key][whole]
            part = np.flatnonzero(~whole)
            if not part.size:
                break
            handover = n_h[part] * scene.dt
            tail = self.quasistatic(rows=need[part], t_start=handover, y_start=self._handover_state(need[part],
                                                                                                  dyn["final"][part]))
            late = scene.times_s[None, :] > handover[:, None]
            dyn["rows"][part] = np.where(late[..., None], tail["rows"], dyn["rows"][part])
            dyn["status"][part] = np.maximum(dyn["status"][part], tail["status"])
            dyn["lag"][part] = tail["lag"]
            dyn["qs_steps"][part] = tail["qs_steps"]
            dyn["handover"][part] = handover
            ok = (tail["lag"] <= self.max_lag) & (tail["status"] == L.STATUS_OK)
            for key in self._KEYS:
                out[key][need[part[ok]]] = dyn[key][part[ok]]
            retry = part[~ok]
            t_handover = np.maximum(self._handover_times(need[retry], tail["lag_inst"][~ok], tail["lag_acc"][~ok],
                                                         tail["status"][~ok]), handover[~ok] + scene.dt)
            need = need[retry]
        n_qs = int(np.sum(out["handover"] == 0.0))
        n_dyn = int(np.sum(~np.isfinite(out["handover"])))
        log.info("case %s: fidelity auto: %d quasi-static, %d dynamic then quasi-static, %d dynamic "
                 "(of %d; max_lag %.3g)", scene.case_name, n_qs, len(P) - n_qs - n_dyn, n_dyn, len(P), self.max_lag)
        return out

    def _handover_times(self, rows: np.ndarray, inst: np.ndarray, acc: np.ndarray,
                        status: np.ndarray) -> np.ndarray:
        """Earliest time [s] after which a quasi-static run of samples ``rows`` stays within max_lag.

        From the per-output-interval validity terms ``inst``, ``acc`` [len(rows), K] of a
        quasi-static run: the first interval k with max(instantaneous lag from k on) + (drift summed
        from k on) <= max_lag, and no earlier than the last interval whose instantaneous lag exceeded
        max_lag plus the decay time of its ringing, ln(1/max_lag) m / gamma_n. Failed runs: inf.
        """
        times = self.scene.times_s
        n_t = len(times)
        tail_max = np.maximum.accumulate(inst[:, ::-1], axis=1)[:, ::-1]
        tail_sum = np.cumsum(acc[:, ::-1], axis=1)[:, ::-1]
        fine = tail_max + tail_sum <= self.max_lag
        k = np.where(fine.any(axis=1), np.argmax(fine, axis=1), n_t)
        start = np.where(k > 0, times[np.clip(k - 1, 0, n_t - 1)], 0.0)
        start[k >= n_t] = np.inf
        violated = inst > self.max_lag
        last = n_t - 1 - np.argmax(violated[:, ::-1], axis=1)
        settle = -np.log(self.max_lag) * self.P[rows, L.MASS] / self.P[rows, L.DAMPING]
        t_h = np.where(violated.any(axis=1), np.maximum(start, times[last] + settle), start)
        return np.where(status == L.STATUS_OK, t_h, np.inf)

    def _handover_state(self, rows: np.ndarray, final: np.ndarray) -> np.ndarray:
        """Quasi-static start state from the dynamic kernel's final state (the velocity is dropped)."""
        y0 = np.empty((len(rows), QS.N_STATE))
        y0[:, 0] = 2.0 * self.P[rows, L.RADIUS] - 2.0 * final[:, L.FINAL_HALF_DISTANCE]
        y0[:, 1] = final[:, L.FINAL_PLASTIC]
        y0[:, 2] = final[:, L.FINAL_T1]
        y0[:, 3] = final[:, L.FINAL_T2]
        y0[:, 4] = final[:, L.FINAL_ABSORBED]
        y0[:, 5] = final[:, L.FINAL_CONVECTED]
        y0[:, 6] = final[:, L.FINAL_RADIATED]
        return y0
