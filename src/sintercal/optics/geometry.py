"""Doublet geometry: mass-conserving diameter growth and the sphere/beam layout (SI units).

Argument convention: ``r = δ/(2R)`` (``δ = 2R − L``, ``L`` the centre distance, ``R`` the original
radius). ``r = 0`` is tangency, ``r = 1`` full coalescence (``L = 0``), ``r < 0`` a gap.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Start plane of the rays, as a multiple of the enlarged diameter above the substrate (reference
#: tracer: 1.15 d'); it fixes the phase of the marching steps and has no effect on exact tracing.
START_HEIGHT_FACTOR = 1.15


def enlarged_diameter_ratio(centre_distance_ratio: float) -> float:
    """Enlarged diameter ``d'/D0`` that keeps the union volume equal to two original spheres.

    Solves ``2V(d') − V_lens(d', L) = 2V(D0)``, i.e. ``2x³ + 3lx² − l³ − 4 = 0`` with ``x = d'/D0``
    and ``l = L/D0``, by Cardano's formula (one real root for ``l ≥ 0``).

    Parameters
    ----------
    centre_distance_ratio : float
        ``l = L/D0`` (dimensionless). For ``l ≥ 1`` the spheres do not overlap and ``x = 1``.

    Returns
    -------
    float
        ``x = d'/D0``; ``2^(1/3)`` at ``l = 0``.
    """
    l = float(centre_distance_ratio)
    if l >= 1.0:
        return 1.0
    a = np.cbrt(l**3 + 8.0 + 4.0 * np.sqrt(l**3 + 4.0))
    return float(0.5 * (a + l * l / a - l))


@dataclass(frozen=True)
class DoubletGeometry:
    """Sphere centres and the beam frame of one doublet configuration (metres, unit vectors).

    Sphere ``i`` has centre ``centres[i]`` and radius ``sphere_radius_m`` (= d'/2); both rest on the
    mirror plane z = 0. The midpoint between the centres is at (0, 0, d'/2); the central ray passes
    through it with direction ``(0, sin θ, −cos θ)`` (θ from the downward bed normal, in the y–z plane).
    """

    overlap_ratio: float
    original_radius_m: float
    centre_distance_m: float
    enlarged_diameter_m: float
    angle_deg: float

    @property
    def sphere_radius_m(self) -> float:
        return 0.5 * self.enlarged_diameter_m

    @property
    def overlap_m(self) -> float:
        """δ = 2R − L (metres, negative for a gap)."""
        return 2.0 * self.original_radius_m - self.centre_distance_m

    @property
    def centres(self) -> np.ndarray:
        a, h = self.sphere_radius_m, 0.5 * self.centre_distance_m
        return np.array([[-h, 0.0, a], [h, 0.0, a]])

    @property
    def direction(self) -> np.ndarray:
        t = np.radians(self.angle_deg)
        return np.array([0.0, np.sin(t), -np.cos(t)])

    @property
    def start_height_m(self) -> float:
        return START_HEIGHT_FACTOR * self.enlarged_diameter_m

    @property
    def box(self) -> np.ndarray:
        """Escape box ``[xmin, xmax, ymin, ymax, ztop]`` around the spheres (metres)."""
        a, h = self.sphere_radius_m, 0.5 * self.centre_distance_m
        return np.array([-h - a, h + a, -a, a, self.start_height_m])

    def seed_points(self, disc_xy: np.ndarray) -> np.ndarray:
        """Map beam-disc offsets to ray starting points on the start plane.

        Parameters
        ----------
        disc_xy : ndarray, shape (N, 2)
            Offsets (metres) in the beam cross-section: x along the bed x axis, y along the in-plane
            perpendicular ``(0, cos θ, sin θ)``.

        Returns
        -------
        ndarray, shape (N, 3)
            Points on the plane z = ``start_height_m`` whose rays are parallel to the central ray.
        """
        t = np.radians(self.angle_deg)
        z0 = self.start_height_m
        a = self.sphere_radius_m
        y_central = -(z0 - a) * np.tan(t)  # central ray crosses z0 here, reaches (0, 0, a)
        pts = np.empty((disc_xy.shape[0], 3))
        pts[:, 0] = disc_xy[:, 0]
        pts[:, 1] = y_central + disc_xy[:, 1] / np.cos(t)  # horizontal footprint of the tilted disc
        pts[:, 2] = z0
        return pts


def doublet_geometry(overlap_ratio: float, radius_m: float, angle_deg: float = 30.0) -> DoubletGeometry:
    """Geometry of the doublet at overlap ratio ``r = δ/(2R)`` (``−1 ≤ r ≤ 1``, validated by caller)."""
    d0 = 2.0 * radius_m
    l_ratio = 1.0 - overlap_ratio
    return DoubletGeometry(
        overlap_ratio=float(overlap_ratio),
        original_radius_m=float(radius_m),
        centre_distance_m=float(d0 * l_ratio),
        enlarged_diameter_m=float(d0 * enlarged_diameter_ratio(l_ratio)),
        angle_deg=float(angle_deg),
    )
