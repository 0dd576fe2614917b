"""The spring laws of the pair (mercurydpm, mercurydpm_stable, paper): checks, packer, runner.

The three laws share the inertial kernel (:mod:`.integrator`) and the quasi-static one
(:mod:`.quasistatic`), which take the law's code as an argument; this module turns a scene and its
parameter matrix into their runs under a fidelity (``dynamic``, ``quasistatic`` or ``auto``, the
per-sample hand-over between the two; docs/engine.md, "Fidelity").
"""

from __future__ import annotations

import logging
import math

import numpy as np

from ..config.parameters import MODEL_PARAMETERS
from ..errors import InputError
from . import layout as L
from . import quasistatic as QS
from .contact import equilibrium_plastic_overlap
from .heat import STEFAN_BOLTZMANN
from .integrator import run_batch
from .quasistatic import run_batch_qs
from .result import SimulationResult

log = logging.getLogger(__name__)

#: hand-overs tried per sample under ``auto`` before it runs dynamic throughout
MAX_HANDOVERS = 3


def check(v: dict, scene) -> None:
    """Refuse values the spring laws cannot run (finiteness is checked for every law beforehand)."""
    where = f"case {scene.case_name!r}"
    for name, arr in v.items():
        if MODEL_PARAMETERS[name].positive and np.any(arr < 0):
            raise InputError(f"{where}: parameter {name!r} must be >= 0, got {float(arr[arr < 0][0])!r} "
                             f"[{MODEL_PARAMETERS[name].unit}]")
    for name in ("stiffness", "surface_tension", "sinter_adhesion_ratio", "compliance", "plasticity_depth"):
        if np.any(v[name] <= 0):
            raise InputError(f"{where}: parameter {name!r} must be > 0, got {float(v[name][v[name] <= 0][0])!r}")
    e = v["restitution"]
    if np.any((e <= 0) | (e > 1)):
        raise InputError(f"{where}: restitution must lie in (0, 1], got {float(e[(e <= 0) | (e > 1)][0])!r}")
    eps = v["emissivity"]
    if np.any(eps > 1):  # a grey body emits at most as a black one
        raise InputError(f"{where}: emissivity must lie in [0, 1], got {float(eps[eps > 1][0])!r}")
    if np.any(v["k2max_ratio"] <= 1):
        raise InputError(f"{where}: k2max_ratio must exceed 1, got {v['k2max_ratio'].min()!r}")
    x0 = v["initial_neck_ratio"]
    if np.any((x0 < 0) | (x0 >= 1)):
        raise InputError(f"{where}: initial_neck_ratio must lie in [0, 1), got {float(x0[(x0 < 0) | (x0 >= 1)][0])!r}")
    if scene.sinter_type == "viscoelastic":
        if np.any(v["separation_distance"] <= 0) or np.any(v["fluidity"] < 0):
            raise InputError(f"{where}: separation_distance must be > 0 and fluidity >= 0")


def _check_stability(P: np.ndarray, dt: float, scene) -> None:
    """Refuse a Δt above the explicit limits (velocity Verlet: ω dt < 2; explicit heat: dt < 2τ)."""
    omega = np.sqrt(P[:, L.K2MAX] / (P[:, L.MASS] / 2.0))
    worst = float(np.max(omega * dt))
    if worst >= 1.9:
        limit = 1.9 / float(np.max(omega))
        raise InputError(f"case {scene.case_name!r}: time step {dt:.3e} s exceeds the explicit stability limit "
                         f"{limit:.3e} s of the stiffest contact (k2max = {P[np.argmax(omega), L.K2MAX]:.3e} N/m); "
                         f"raise integration.steps_per_collision or lower integration.time_step_s")
    if scene.heat:
        t_hot = scene.material["melting_temperature_K"] + 300.0
        area = 4.0 * math.pi * scene.radius**2 * 1.1
        conductance = P[:, L.CONVECTION] * area + 4.0 * P[:, L.EMISSIVITY] * STEFAN_BOLTZMANN * area * t_hot**3 \
            + P[:, L.CONDUCTIVITY] * 2.0 * math.pi * scene.radius  # neck conductance bound (delta <= 2R)
        tau = P[:, L.MASS] * P[:, L.HEAT_CAPACITY] / conductance
        if dt >= float(np.min(tau)):
            raise InputError(f"case {scene.case_name!r}: time step {dt:.3e} s is not below the thermal time "
                             f"scale {float(np.min(tau)):.3e} s; lower integration.max_time_step_s")


def pack(P: np.ndarray, v: dict, scene) -> None:
    """The spring laws' start state: the initial plastic overlap at rest (``scene.initial_state``
    ``equilibrium``), then the explicit stability limits of Δt (refused with a clear error)."""
    if scene.initial_state == "equilibrium":
        plastic0 = np.empty(len(P))
        equilibrium_plastic_overlap(P, plastic0)
        P[:, L.PLASTIC0] = plastic0
    _check_stability(P, scene.dt, scene)


def run(scene, P: np.ndarray, fidelity: str, *, law: str) -> SimulationResult:
    """Run the rows of ``P`` with spring law ``law`` under ``fidelity``; see :func:`sintercal.engine.simulate`."""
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


def warm(scene, P: np.ndarray, group: str, *, law: str) -> None:
    """Run the kernel of ``group`` (``dynamic`` or ``quasistatic``) once, without the model-validity
    report: under ``auto`` the quasi-static kernel only ever runs where its criterion holds, so a
    forced warm-up run must not warn about a model the case never uses outside its validity."""
    runner = _Runner(scene, P, law)
    if group == "quasistatic":
        runner.quasistatic()
    else:
        runner.dynamic(np.full(len(P), scene.n_steps))


def _allocate_rows(n: int, k: int) -> np.ndarray:
    """Output rows of both kernels: NaN until written, regime 0 (no contact)."""
    rows = np.full((n, k, L.N_ROW), np.nan)
    rows[..., L.ROW_REGIME] = L.REGIME_NONE
    return rows


def _from_the_start(n: int, k: int) -> tuple:
    """The dynamic kernel's ``resume`` for ``n`` runs from the scene's start: no steps taken, no
    state, ``k`` empty output rows each."""
    return np.zeros(n, dtype=np.int64), np.full((n, L.N_FINAL), np.nan), _allocate_rows(n, k)


class _Runner:
    """The two kernels on one parameter matrix, and the per-sample hand-over between them."""

    _KEYS = ("rows", "status", "handover", "lag", "qs_steps")  # per-sample results of both kernels

    def __init__(self, scene, P: np.ndarray, law: str):
        self.scene, self.P, self.law = scene, P, L.LAWS[law]
        qs = scene.quasistatic
        self.rtol, self.max_lag, self.max_steps = float(qs["rtol"]), float(qs["max_lag"]), int(qs["max_steps"])
        r0, dr, e1, e2 = scene.absorption
        self.table = (float(r0), float(dr), np.ascontiguousarray(e1, dtype=float),
                      np.ascontiguousarray(e2, dtype=float))

    def dynamic(self, n_steps: np.ndarray, rows=None, resume=None) -> dict:
        """The dynamic kernel up to ``n_steps`` completed steps per sample; ``resume``
        ``(start_steps, start, rows)`` continues runs that reached ``start_steps`` in state ``start``
        (their ``final``), writing the later output rows into their ``rows`` (bit for bit the run
        from the start)."""
        P = self.P if rows is None else self.P[rows]
        n, k = len(P), len(self.scene.out_steps)
        start_steps, start, out_rows = _from_the_start(n, k) if resume is None else resume
        out = {"rows": out_rows, "status": np.zeros(n, dtype=np.int64), "final": np.full((n, L.N_FINAL), np.nan)}
        run_batch(P, self.law, self.scene.dt, np.asarray(n_steps, dtype=np.int64), self.scene.out_steps,
                  self.table, out["rows"], out["final"], out["status"], np.asarray(start_steps, dtype=np.int64),
                  start)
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
        # violates it again moves the hand-over on (at most MAX_HANDOVERS tries, then dynamic
        # throughout), the dynamic run resumed where it stopped, not rerun from the start
        t_handover = self._handover_times(need, out["lag_inst"][need], out["lag_acc"][need], out["status"][need])
        resume = _from_the_start(need.size, len(scene.out_steps))
        for attempt in range(MAX_HANDOVERS + 1):
            if not need.size:
                break
            if attempt == MAX_HANDOVERS:
                t_handover[:] = np.inf
            n_h = np.maximum(np.minimum(np.ceil(t_handover / scene.dt), scene.n_steps).astype(np.int64), resume[0])
            dyn = self.dynamic(n_h, rows=need, resume=resume)
            whole = (n_h >= scene.n_steps) | (dyn["status"] != L.STATUS_OK)  # done, or failed on the way
            for key in self._KEYS:
                out[key][need[whole]] = dyn[key][whole]
            part = np.flatnonzero(~whole)
            if not part.size:
                break
            handover = n_h[part] * scene.dt
            tail = self.quasistatic(rows=need[part], t_start=handover, y_start=self._handover_state(need[part],
                                                                                                  dyn["final"][part]))
            ok = (tail["lag"] <= self.max_lag) & (tail["status"] == L.STATUS_OK)
            done = need[part[ok]]
            late = scene.times_s[None, :] > handover[ok, None]
            out["rows"][done] = np.where(late[..., None], tail["rows"][ok], dyn["rows"][part[ok]])
            out["status"][done] = L.STATUS_OK
            out["lag"][done] = tail["lag"][ok]
            out["qs_steps"][done] = tail["qs_steps"][ok]
            out["handover"][done] = handover[ok]
            retry = part[~ok]
            t_handover = np.maximum(self._handover_times(need[retry], tail["lag_inst"][~ok], tail["lag_acc"][~ok],
                                                         tail["status"][~ok]), handover[~ok] + scene.dt)
            need = need[retry]
            resume = (n_h[retry], dyn["final"][retry], dyn["rows"][retry])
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
