"""A test scene: three particles in a row, sintering at two contacts (the scene registry's seam).

Physics. Spheres of radii R1, R2, R3 touch in a row at contacts c = (1, 2) and (2, 3). Each
contact sinters isothermally by viscous flow in its small-angle limit, the one the engine's
kinetic law reaches for small necks (Pokluda's theta^2 - theta_0^2 = gamma t / (eta R0) with
a/R0 = theta + O(theta^3); docs/engine.md, "Kinetic pair model"), with the contact's effective
radius R_c = 2 R_i R_j / (R_i + R_j) (R for equal spheres):

    x_c(t)^2 = x_0^2 + gamma t / (eta R_c),        x_c = a_c / R_c,

the centre approach of a contact is delta_c = R_c x_c^2 (the engine's x = sqrt(delta / R)), and
the chain's shrinkage is the summed approach over the initial length L0 = 2 (R1 + R2 + R3):

    s(t) = sum_c (delta_c(t) - delta_c(0)) / L0 = 2 gamma t / (eta L0)   (independent of the radii).

Observables: ``neck_ratio`` (contact 1-2), ``far_neck_ratio`` (contact 2-3), ``shrinkage``; the
viscosity eta is the model parameter ``viscosity`` [Pa s], gamma the case's fixed
``surface_tension`` (default: the material's), x_0 the case's fixed ``initial_neck_ratio``. The radii are ``scene.radii_m`` (:attr:`sintercal.config.case_types.Scene.extra`).
"""

from __future__ import annotations

import numpy as np

from sintercal.engine import model_values
from sintercal.scenes import Observable, SceneKind, SceneModel, register_scene

#: run arrays [N, K] and their units (kept by the batch files)
UNITS = {"times_s": "s", "neck_ratio": "1", "far_neck_ratio": "1", "shrinkage": "1"}


def contact_radii(radii) -> np.ndarray:
    """Effective radii R_c = 2 R_i R_j / (R_i + R_j) [m] of the contacts (1, 2) and (2, 3)."""
    r = np.asarray(radii, dtype=float)
    return 2.0 * r[:-1] * r[1:] / (r[:-1] + r[1:])


def chain(times_s, eta, gamma, x0, radii) -> dict:
    """Neck ratios [N, 2, K] and shrinkage [N, K] at ``times_s`` for viscosities ``eta[N]``."""
    t = np.asarray(times_s, dtype=float)[None, None, :]
    rc = contact_radii(radii)[None, :, None]
    eta = np.asarray(eta, dtype=float)[:, None, None]
    x2 = x0 ** 2 + gamma * t / (eta * rc)
    approach = rc * x2 - rc * x0 ** 2  # delta_c(t) - delta_c(0)
    shrinkage = approach.sum(axis=1) / (2.0 * np.sum(radii))
    return {"neck": np.sqrt(x2), "shrinkage": shrinkage}


class ChainModel(SceneModel):
    """The batch model of the three-particle row: the closed form above per sample."""

    def runs(self, theta) -> dict:
        theta = np.atleast_2d(np.asarray(theta, dtype=float))
        names = [p.name for p in self.case.parameters]
        scene = self.case.scene
        gamma = float(self.case.fixed.get("surface_tension", self.case.material["surface_tension_N_m"]))
        x0 = float(self.case.fixed["initial_neck_ratio"])
        out = {}
        for exp in self.case.experiments:
            values = model_values(self.case, {n: theta[:, j] for j, n in enumerate(names)}, exp.name)
            times = np.unique(np.r_[0.0, np.concatenate([t for t, _ in exp.data.values()])])
            c = chain(times, values["viscosity"], gamma, x0, scene.extra["radii_m"])
            out[exp.name] = {"times_s": times, "neck_ratio": c["neck"][:, 0], "far_neck_ratio": c["neck"][:, 1],
                                "shrinkage": c["shrinkage"], "units": dict(UNITS), "dt_s": float("nan"),
                                "wall_time_s": 0.0, "fidelity": "analytic"}
        return out


def _build(case, absorption=None, temperature_mode: str = "mean") -> ChainModel:
    return ChainModel(case, THREE_IN_A_ROW)


_NECK = {"kind": "estimated", "scale": 0.01, "shape": 1.0}
THREE_IN_A_ROW = SceneKind(
    "three_in_a_row",
    {"neck_ratio": Observable("neck_ratio", "-", 0.0, "neck_ratio", _NECK, ("neck_ratio", "-", 0.0)),
     "far_neck_ratio": Observable("far_neck_ratio", "-", 0.0, "far_neck_ratio", _NECK,
                                  ("far_neck_ratio", "-", 0.0)),
     "shrinkage": Observable("shrinkage", "-", 0.0, "shrinkage", {"kind": "estimated", "scale": 1e-3, "shape": 1.0},
                             ("shrinkage", "-", 0.0))},
    _build, "three spheres in a row, isothermal viscous sintering at both contacts (closed form)")


def register() -> SceneKind:
    """Register the scene (idempotent) and return it."""
    return register_scene(THREE_IN_A_ROW)
