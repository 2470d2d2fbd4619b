"""One state of a run: the frame type the loadings produce, ``dembench.io`` stores and
``dembench.measure`` reads.

:class:`Frame` uses the in-memory spelling of docs/data-model.md (``positions``,
``angles``, ...), the same as ``Simulation.state``; :data:`VARIABLES` maps its
stored attributes to the variables of ``trajectory.nc``, which keep their on-disk
names (``position``, ``angle``, ...). That table is the only place the two
spellings meet.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Frame attribute -> trajectory.nc variable, for the per-frame parts a trajectory stores.
VARIABLES = {
    "step": "step",
    "time": "time",
    "positions": "position",
    "angles": "angle",
    "velocities": "velocity",
    "spins": "spin",
    "contact_i": "contact_i",
    "contact_j": "contact_j",
    "contact_point": "contact_point",
    "contact_normal": "contact_normal",
    "contact_force": "contact_force",
    "contact_overlap": "contact_overlap",
    "boundary": "boundary",
}

#: trajectory.nc variable -> Frame attribute (the inverse of :data:`VARIABLES`).
ATTRIBUTES = {v: k for k, v in VARIABLES.items()}

CONTACT_ATTRIBUTES = ("contact_i", "contact_j", "contact_point", "contact_normal",
                      "contact_force", "contact_overlap")


@dataclass(kw_only=True, eq=False)
class Frame:
    """One stored or current state of a run; optional parts are None where absent.

    Frames compare by identity (``==`` of array fields has no single truth value).

    Attributes
    ----------
    step : int or None
        Time step number (None for synthetic frames without one).
    time : float
        Simulated time, s.
    positions : (N, 2) float64
        Particle centroids, m.
    angles : (N,) float64
        Body rotations, counter-clockwise, integrated (never wrapped), rad.
    velocities : (N, 2) float64 or None
        Centroid velocities, m/s.
    spins : (N,) float64 or None
        Angular velocities, rad/s.
    contact_i, contact_j : (C,) int64 or None
        Particle ids of the touching contacts, particle pairs first;
        ``contact_j = -1 - w`` for a contact with wall ``w``.
    contact_point : (C, 2) float64 or None
        Point of application (chord midpoint), m.
    contact_normal : (C, 2) float64 or None
        Unit normal, from i to j.
    contact_force : (C, 2) float64 or None
        Total force exerted by i on j, N/m.
    contact_overlap : (C,) float64 or None
        Overlap areas, m^2.
    boundary : (M, 2) float64 or None
        Specimen outline (platens and membrane), polygon vertices in order, m.

    The loading's measures of the state (``BiaxialTest.frame()``; not stored in
    ``trajectory.nc``, so None in frames read back):

    axial_strain : float or None
        (H0 - H) / H0 from the platen gap, compression positive.
    volumetric_strain : float or None
        (V0 - V) / V0 from the outline area, compression positive.
    specimen_area : float or None
        Area inside the outline, m^2.
    sigma1_boundary, sigma3_boundary : float or None
        Axial (platens) and lateral (membrane or side walls) boundary stresses,
        compression positive, Pa.
    love_weber_stress : (2, 2) float64 or None
        Average stress of all forces on the particles (contacts, platens,
        membrane), Pa.
    boundary_stress : (2, 2) float64 or None
        Virial of the boundary loads alone, (1/A) sum x (x) f, Pa.
    membrane_stress : (2, 2) float64 or None
        Virial of the membrane loads alone, Pa (None with side walls).
    inertial_number : float or None
        Inertial number of the loading.
    energy : dict or None
        ``Simulation.energy()``: named energies and losses, J/m.
    """

    step: int | None = None
    time: float
    positions: np.ndarray
    angles: np.ndarray
    velocities: np.ndarray | None = None
    spins: np.ndarray | None = None
    contact_i: np.ndarray | None = None
    contact_j: np.ndarray | None = None
    contact_point: np.ndarray | None = None
    contact_normal: np.ndarray | None = None
    contact_force: np.ndarray | None = None
    contact_overlap: np.ndarray | None = None
    boundary: np.ndarray | None = None
    axial_strain: float | None = None
    volumetric_strain: float | None = None
    specimen_area: float | None = None
    sigma1_boundary: float | None = None
    sigma3_boundary: float | None = None
    love_weber_stress: np.ndarray | None = None
    boundary_stress: np.ndarray | None = None
    membrane_stress: np.ndarray | None = None
    inertial_number: float | None = None
    energy: dict | None = None

    @property
    def has_contacts(self) -> bool:
        return self.contact_i is not None and self.contact_j is not None

    def overlap_pairs(self):
        """(i, j, area) of the particle-particle contacts with their overlap areas, or None."""
        if self.contact_overlap is None or not self.has_contacts:
            return None
        pp = self.contact_j >= 0
        return self.contact_i[pp], self.contact_j[pp], self.contact_overlap[pp]
