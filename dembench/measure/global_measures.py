"""Whole-specimen (global) measures of one frame of a biaxial test.

:func:`global_measures` takes a :class:`dembench.frame.Frame` (``BiaxialTest.frame()``,
or :func:`dembench.io.read_frame`), the static particle data and a
:class:`Reference` (the state at the start of shearing) and returns a flat
dict of floats; :data:`UNITS` gives every key's units and long name (it is the
units table of ``global.nc``).

Conventions
-----------
* Compression positive throughout, as in the paper: axial strain
  ``eps_a = (H0 - H) / H0``, the loading's value (``frame.axial_strain``, from
  the platen gap) when the frame has it, else from the height (y extent) of the
  outline (``axial_strain_outline``, always reported); volumetric
  strain, eq. (2), ``eps_v = (V0 - V) / V0`` with V the area enclosed by the
  specimen outline (``frame.boundary``); dilation is negative.
* ``void_ratio``: the void ratio of the *specimen region*, the area inside the
  outline ``frame.boundary``, ``e = (A - A_s) / A_s`` with A_s the particle
  area clipped to the outline (overlaps of touching particles counted once,
  :class:`dembench.measure.voids.ExactClipper`). It is the region ``local.nc``
  clips its masks to and partitions in eq. (4) (docs/local-measures.md, "One
  specimen region"), so global and local void ratios compare directly. The
  membrane outline runs through the outermost vertex of each bin, so about
  2 % of the particle area lies outside it; ``void_ratio_direct`` counts all of
  it and is lower by 0.02-0.03 on the shipped specimen. ``void_ratio_interior`` is the same
  for the outline shrunk by one mean equivalent diameter: the membrane spans the surface
  voids instead of entering them, and the difference is that layer's share.
* Void ratio from eq. (3), ``e = (1 + e0) (1 - eps_v) - 1``, exact (not a
  small-strain form) when the solid area is constant, since V = V_s (1 + e).
  ``e0`` is the direct void ratio of the reference frame unless given.
  The direct void ratio is ``e = (V - V_s) / V_s``, V_s the solid area: the sum
  of the particle areas minus the overlap areas of particle-particle contacts
  (each counted once) and of wall contacts (that part of a particle lies behind
  a platen, outside the outline). The two agree to the change of the overlaps.
* Axis 1 is y (the platens), axis 3 is x (the membrane). ``sigma1_boundary`` and
  ``sigma3_boundary`` are the loading's boundary stresses, taken from the frame.
  The Love-Weber stress ``sigma = (1/V) sum f (x) l`` (centroid-to-centroid
  branch vectors, wall contacts excluded, :func:`fabric.love_weber_stress`,
  docs/data-model.md) misses the half-particle layer along the outline, so it
  falls short of the boundary stress by a relative amount of the order of
  (particle size) / (specimen size). ``*_love_weber_walls`` adds the wall
  contacts with branch vectors from the centroid to the contact point; in static
  equilibrium with all external forces being wall contacts it equals the
  boundary stress. Membrane loads are not contacts and are in neither: along
  an inclined membrane segment they also carry axial load, so with a membrane
  neither variant equals the boundary stress exactly. When the frame carries the
  loading's ``love_weber_stress`` (2, 2) -- the average stress of *all* forces on
  the particles, membrane loads included, equal to the boundary stress in static
  equilibrium -- it is reported as ``*_love_weber_all`` with its agreement. The
  boundary scalars are not the boundary's average stress: platen friction
  carries lateral load and a bulging membrane axial load. When the frame also
  carries ``boundary_stress`` (the virial of the boundary loads) it is reported
  as ``*_boundary_virial`` (``sigma3_membrane``: the membrane's loads alone, from
  ``membrane_stress``), and ``inertia_residual`` (the largest component of
  their difference over the mean stress) measures the particles' inertia alone.
  Agreement is reported as ``(love_weber - boundary) / boundary``.
* Fabric: normalised tensors and anisotropy ``a = 2 (f1 - f2)`` with the major
  direction, from :mod:`dembench.measure.fabric` (particle-particle contacts
  only; orientation fabric of the long axes, NaN for isotropic shapes such as
  regular pentagons).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..frame import Frame
from ..geometry import polar_second_moment, signed_area
from ._common import MeasureError
from .fabric import contact_fabric, coordination_number, love_weber_stress, orientation_fabric

#: the definitions of the void ratio an initial e0 is judged on -> the variable that holds it
VOID_RATIO_DEFINITIONS = {"outline": "void_ratio", "interior": "void_ratio_interior"}

UNITS = {
    "axial_strain": ("1", "axial strain (H0 - H) / H0, compression positive (the loading's "
                          "platen value if given, else the outline's)"),
    "axial_strain_outline": ("1", "axial strain from the height of the outline"),
    "volumetric_strain": ("1", "volumetric strain (V0 - V) / V0 from the outline area, "
                               "compression positive"),
    "specimen_area": ("m2", "area enclosed by the specimen outline"),
    "specimen_height": ("m", "height (y extent) of the specimen outline"),
    "specimen_width": ("m", "width (x extent) of the specimen outline"),
    "solid_area": ("m2", "particle area minus contact overlaps"),
    "sigma1_boundary": ("Pa", "axial stress on the platens, compression positive"),
    "sigma3_boundary": ("Pa", "lateral (confining) stress on the membrane, compression positive"),
    "stress_ratio": ("1", "principal stress ratio sigma1 / sigma3 from the boundary"),
    "mean_stress": ("Pa", "(sigma1 + sigma3) / 2 from the boundary"),
    "deviatoric_stress": ("Pa", "(sigma1 - sigma3) / 2 from the boundary"),
    "sigma1_love_weber": ("Pa", "axial (yy) Love-Weber stress of the particle-particle contacts"),
    "sigma3_love_weber": ("Pa", "lateral (xx) Love-Weber stress of the particle-particle contacts"),
    "sigma13_love_weber": ("Pa", "shear (xy, symmetric part) Love-Weber stress"),
    "stress_ratio_love_weber": ("1", "principal stress ratio s1 / s2 of the Love-Weber stress"),
    "principal_angle_love_weber": ("rad", "direction of the major principal Love-Weber stress "
                                          "from the x axis"),
    "sigma1_love_weber_walls": ("Pa", "axial Love-Weber stress with the wall contacts "
                                      "(centroid-to-contact-point branches)"),
    "sigma3_love_weber_walls": ("Pa", "lateral Love-Weber stress with the wall contacts"),
    "sigma1_love_weber_all": ("Pa", "axial average stress of all forces on the particles "
                                    "(contacts, platens, membrane), from the loading"),
    "sigma3_love_weber_all": ("Pa", "lateral average stress of all forces on the particles"),
    "sigma1_boundary_virial": ("Pa", "axial (yy) average stress of the boundary loads alone "
                                     "(platens and membrane, (1/A) sum x (x) f), from the loading"),
    "sigma3_boundary_virial": ("Pa", "lateral (xx) average stress of the boundary loads alone"),
    "sigma3_membrane": ("Pa", "lateral (xx) average stress of the membrane loads alone: the "
                              "confinement the membrane holds (the rest of the boundary "
                              "virial is the platens' friction)"),
    "inertia_residual": ("1", "largest |sigma_all - sigma_boundary_virial| component over the "
                              "mean boundary stress: the particles' inertia (0 in static "
                              "equilibrium)"),
    "sigma1_agreement": ("1", "(sigma1_love_weber - sigma1_boundary) / sigma1_boundary"),
    "sigma3_agreement": ("1", "(sigma3_love_weber - sigma3_boundary) / sigma3_boundary"),
    "sigma1_agreement_walls": ("1", "(sigma1_love_weber_walls - sigma1_boundary) / sigma1_boundary"),
    "sigma3_agreement_walls": ("1", "(sigma3_love_weber_walls - sigma3_boundary) / sigma3_boundary"),
    "sigma1_agreement_all": ("1", "(sigma1_love_weber_all - sigma1_boundary) / sigma1_boundary"),
    "sigma3_agreement_all": ("1", "(sigma3_love_weber_all - sigma3_boundary) / sigma3_boundary"),
    "void_ratio": ("1", "void ratio of the specimen region (A - A_s) / A_s, A the area inside "
                        "the outline, A_s the particle area clipped to it (overlaps once); "
                        "the region local.nc uses"),
    "solid_area_in_outline": ("m2", "particle area inside the outline (overlaps counted once)"),
    "void_ratio_interior": ("1", "void ratio of the outline shrunk by one mean equivalent "
                                 "diameter: the specimen without the surface voids the "
                                 "membrane bridges"),
    "void_ratio_eq3": ("1", "global void ratio (1 + e0)(1 - eps_v) - 1, paper eq. (3)"),
    "void_ratio_direct": ("1", "global void ratio (V - V_s) / V_s from the areas"),
    "void_ratio_difference": ("1", "void_ratio_direct - void_ratio_eq3"),
    "coordination_number": ("1", "particle-particle contacts per particle"),
    "mechanical_coordination_number": ("1", "contacts per particle, rattlers (<= 1 contact) excluded"),
    "n_contacts": ("1", "particle-particle contacts"),
    "n_wall_contacts": ("1", "particle-wall contacts"),
    "contact_anisotropy": ("1", "contact-normal fabric anisotropy 2 (f1 - f2)"),
    "contact_anisotropy_direction": ("rad", "major direction of the contact-normal fabric"),
    "orientation_anisotropy": ("1", "particle-orientation fabric anisotropy 2 (f1 - f2)"),
    "orientation_anisotropy_direction": ("rad", "major direction of the particle long axes"),
    "mean_abs_rotation": ("rad", "mean |rotation| of the particles since the reference frame"),
    "kinetic_energy": ("J m-1", "kinetic energy (translation and rotation)"),
    "elastic_energy": ("J m-1", "elastic energy stored in the contacts"),
    "boundary_work": ("J m-1", "work done on the particles by walls (and membrane)"),
    "energy_balance_error": ("J m-1", "energy balance error (stored + dissipated - work input), "
                                      "change since the start of the simulation"),
    "energy_balance_relative": ("1", "energy balance error / max(|boundary work|, elastic energy)"),
    "inertial_number": ("1", "inertial number of the loading"),
    "volumetric_strain_loading": ("1", "volumetric strain as reported by the loading"),
}


def polygon_area(vertices) -> float:
    """Area of a simple polygon (M, 2) given in order (either orientation), m^2."""
    v = np.asarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 3:
        raise MeasureError(f"boundary: expected a polygon of shape (M >= 3, 2), got {v.shape}")
    return abs(signed_area(v))


def solid_area(static, frame: Frame) -> float:
    """Particle area minus the overlap areas of the contacts in the frame, m^2."""
    si = np.asarray(static["shape_index"], dtype=np.int64)
    total = float(np.sum(np.asarray(static["shape_area"], dtype=np.float64)[si]))
    if frame.contact_overlap is not None:
        total -= float(np.sum(frame.contact_overlap))
    return total


def outline_solid_area(static, frame: Frame) -> float:
    """Particle area inside the frame's outline, overlaps of touching particles counted once, m^2.

    The overlaps are the frame's ``contact_overlap`` (the engine's exact overlap
    areas) when it has them, else found and intersected with shapely.
    """
    return _clipper(static, frame).solid(_outline_region(frame))


def interior_region(static, region):
    """``region`` (the outline, a shapely geometry) shrunk by one mean equivalent diameter.

    Along the outline the membrane spans the surface voids from vertex to vertex instead of
    entering them, so the layer within about a particle of it is looser than the bulk;
    this region leaves that layer out.
    """
    from .voids import _mean_diameter

    return region.buffer(-_mean_diameter(np.asarray(static["local_vertices"], dtype=np.float64),
                                         np.asarray(static["n_vertices"], dtype=np.int64),
                                         np.asarray(static["shape_index"], dtype=np.int64)))


def _outline_region(frame):
    import shapely

    region = shapely.Polygon(np.asarray(frame.boundary, dtype=np.float64))
    return region if region.is_valid else shapely.make_valid(region)


def _clipper(static, frame):
    """The frame's particles as an ExactClipper (engine overlaps when the frame has them)."""
    from ..geometry import world_vertices
    from .voids import ExactClipper

    si = np.asarray(static["shape_index"], dtype=np.int64)
    nv = np.asarray(static["n_vertices"], dtype=np.int64)
    verts = world_vertices(np.asarray(static["local_vertices"], dtype=np.float64), nv, si,
                           np.asarray(frame.positions, dtype=np.float64),
                           np.asarray(frame.angles, dtype=np.float64))
    areas = np.asarray(static["shape_area"], dtype=np.float64)[si]
    return ExactClipper(verts, nv[si], areas, pairs=frame.overlap_pairs())


@dataclass
class Reference:
    """State at the start of shearing that the strains, void ratio and rotations refer to.

    Attributes
    ----------
    area : V0, m^2; height : H0, m; void_ratio : e0; angle : (N,) rad
    """

    area: float
    height: float
    void_ratio: float
    angle: np.ndarray

    @classmethod
    def from_frame(cls, frame: Frame, static: dict, void_ratio: float | None = None) -> "Reference":
        """The reference of a frame; ``void_ratio`` e0 defaults to its direct void ratio."""
        b = np.asarray(frame.boundary, dtype=np.float64)
        area = polygon_area(b)
        vs = solid_area(static, frame)
        e0 = (area - vs) / vs if void_ratio is None else float(void_ratio)
        angle = np.asarray(static.get("initial_angle", frame.angles), dtype=np.float64)
        return cls(area, float(np.ptp(b[:, 1])), float(e0), angle.copy())

    def to_dict(self) -> dict:
        return dict(area=self.area, height=self.height, void_ratio=self.void_ratio)


def _kinetic(frame, static):
    si = np.asarray(static["shape_index"], dtype=np.int64)
    lv = np.asarray(static["local_vertices"], dtype=np.float64)
    nv = np.asarray(static["n_vertices"], dtype=np.int64)
    rho = np.broadcast_to(np.asarray(static.get("density", np.nan), dtype=np.float64), si.shape)
    area = np.asarray(static["shape_area"], dtype=np.float64)[si]
    jp = np.array([polar_second_moment(lv[s, :nv[s]]) for s in range(lv.shape[0])])[si]
    v = np.asarray(frame.velocities, dtype=np.float64)
    w = np.asarray(frame.spins, dtype=np.float64)
    return 0.5 * float(np.sum(rho * area * np.sum(v * v, axis=1))) + \
        0.5 * float(np.sum(rho * jp * w * w))


def _ratio(a, b):
    return a / b if b != 0 and np.isfinite(b) else np.nan


def global_measures(frame: Frame, static: dict, reference: Reference) -> dict:
    """Global measures of one frame (see the module docstring for definitions).

    Parameters
    ----------
    frame : Frame with ``positions``, ``angles``, contacts (``contact_i``,
        ``contact_j``, ``contact_normal``, ``contact_force``, and ``contact_point``
        when there are wall contacts; ``contact_overlap`` optional) and ``boundary``;
        the rest is optional: ``velocities``, ``spins``, and the loading's
        ``sigma1_boundary``, ``sigma3_boundary``, ``axial_strain``,
        ``volumetric_strain``, ``inertial_number``, ``love_weber_stress``,
        ``boundary_stress``, ``membrane_stress``, ``energy``
    static : dict with ``shape_index``, ``local_vertices``, ``n_vertices``,
        ``shape_area`` and optionally ``density`` (for the kinetic energy when
        the frame has no ``energy``)
    reference : Reference

    Returns
    -------
    dict name -> float; units in :data:`UNITS`. Measures whose input is missing are NaN.
    """
    for attr in ("positions", "angles", "boundary", "contact_i", "contact_j", "contact_force",
                 "contact_normal"):
        if getattr(frame, attr) is None:
            raise MeasureError(f"frame.{attr}: required for the global measures")
    x = np.asarray(frame.positions, dtype=np.float64)
    n = x.shape[0]
    ci = np.asarray(frame.contact_i, dtype=np.int64)
    cj = np.asarray(frame.contact_j, dtype=np.int64)
    f = np.asarray(frame.contact_force, dtype=np.float64).reshape(-1, 2)
    normal = np.asarray(frame.contact_normal, dtype=np.float64).reshape(-1, 2)
    b = np.asarray(frame.boundary, dtype=np.float64)
    nan = np.nan
    out = dict.fromkeys(UNITS, nan)

    area = polygon_area(b)
    height = float(np.ptp(b[:, 1]))
    out["specimen_area"] = area
    out["specimen_height"] = height
    out["specimen_width"] = float(np.ptp(b[:, 0]))
    out["axial_strain_outline"] = (reference.height - height) / reference.height
    out["axial_strain"] = float(frame.axial_strain) if frame.axial_strain is not None \
        else out["axial_strain_outline"]
    eps_v = (reference.area - area) / reference.area
    out["volumetric_strain"] = eps_v
    if frame.volumetric_strain is not None:
        out["volumetric_strain_loading"] = float(frame.volumetric_strain)
    if frame.inertial_number is not None:
        out["inertial_number"] = float(frame.inertial_number)

    s1 = float(frame.sigma1_boundary) if frame.sigma1_boundary is not None else nan
    s3 = float(frame.sigma3_boundary) if frame.sigma3_boundary is not None else nan
    out.update(sigma1_boundary=s1, sigma3_boundary=s3, stress_ratio=_ratio(s1, s3),
               mean_stress=0.5 * (s1 + s3), deviatoric_stress=0.5 * (s1 - s3))

    pp = cj >= 0
    lw = love_weber_stress(ci, cj, f, x, area)
    st = lw["stress"].values
    out["sigma1_love_weber"] = float(st[1, 1])
    out["sigma3_love_weber"] = float(st[0, 0])
    out["sigma13_love_weber"] = float(0.5 * (st[0, 1] + st[1, 0]))
    out["stress_ratio_love_weber"] = float(lw["stress_ratio"])
    out["principal_angle_love_weber"] = float(lw["principal_angle"])
    # Wall contacts as pseudo-particles at their contact points: the same function then
    # sums f (x) (x_point - x_i) for them.
    wall = ~pp
    if np.any(wall):
        xw = np.vstack([x, np.asarray(frame.contact_point, dtype=np.float64).reshape(-1, 2)[wall]])
        cjw = cj.copy()
        cjw[wall] = n + np.arange(int(wall.sum()))
        stw = love_weber_stress(ci, cjw, f, xw, area)["stress"].values
    else:
        stw = st
    out["sigma1_love_weber_walls"] = float(stw[1, 1])
    out["sigma3_love_weber_walls"] = float(stw[0, 0])
    if frame.love_weber_stress is not None:
        sa = np.asarray(frame.love_weber_stress, dtype=np.float64)
        if sa.shape != (2, 2):
            raise MeasureError(f"frame.love_weber_stress: expected shape (2, 2), got {sa.shape}")
        out["sigma1_love_weber_all"] = float(sa[1, 1])
        out["sigma3_love_weber_all"] = float(sa[0, 0])
        if frame.boundary_stress is not None:
            # the two differ by (1/A) sum_p F_p (x) x_p alone (net forces: inertia)
            sv = np.asarray(frame.boundary_stress, dtype=np.float64).reshape(2, 2)
            out["sigma1_boundary_virial"] = float(sv[1, 1])
            out["sigma3_boundary_virial"] = float(sv[0, 0])
            if frame.membrane_stress is not None:
                out["sigma3_membrane"] = float(np.asarray(frame.membrane_stress,
                                                          dtype=np.float64).reshape(2, 2)[0, 0])
            out["inertia_residual"] = _ratio(float(np.max(np.abs(0.5 * (sa + sa.T) - sv))),
                                             0.5 * float(np.trace(sv)))
    for k, sb in (("1", s1), ("3", s3)):
        for suffix in ("", "_walls", "_all"):
            out[f"sigma{k}_agreement{suffix}"] = _ratio(out[f"sigma{k}_love_weber{suffix}"] - sb, sb)

    clipper, region = _clipper(static, frame), _outline_region(frame)
    out["solid_area_in_outline"] = clipper.solid(region)
    out["void_ratio"] = (area - out["solid_area_in_outline"]) / out["solid_area_in_outline"]
    interior = interior_region(static, region)
    if interior.area > 0.0:
        solid = clipper.solid(interior)
        out["void_ratio_interior"] = (interior.area - solid) / solid
    vs = solid_area(static, frame)
    out["solid_area"] = vs
    out["void_ratio_direct"] = (area - vs) / vs
    out["void_ratio_eq3"] = (1.0 + reference.void_ratio) * (1.0 - eps_v) - 1.0
    out["void_ratio_difference"] = out["void_ratio_direct"] - out["void_ratio_eq3"]

    z = coordination_number(ci, cj, np.ones(n, dtype=bool))
    out["coordination_number"] = float(z["coordination"])
    out["mechanical_coordination_number"] = float(z["mechanical_coordination"])
    out["n_contacts"] = float(pp.sum())
    out["n_wall_contacts"] = float((~pp).sum())
    cf = contact_fabric(normal, select=pp)
    out["contact_anisotropy"] = float(cf["anisotropy"])
    out["contact_anisotropy_direction"] = float(cf["anisotropy_direction"])
    of = orientation_fabric(frame.angles, static["shape_index"], static["local_vertices"],
                            static["n_vertices"])
    out["orientation_anisotropy"] = float(of["anisotropy"])
    out["orientation_anisotropy_direction"] = float(of["anisotropy_direction"])
    out["mean_abs_rotation"] = float(np.mean(np.abs(np.asarray(frame.angles) - reference.angle)))

    energy = frame.energy or {}
    if "kinetic" in energy:
        out["kinetic_energy"] = float(energy["kinetic"])
    elif frame.velocities is not None and frame.spins is not None:
        out["kinetic_energy"] = _kinetic(frame, static)
    if "elastic" in energy:
        out["elastic_energy"] = float(energy["elastic"])
    if "wall_work" in energy or "boundary_work" in energy:
        out["boundary_work"] = float(energy.get("wall_work", 0.0)) + \
            float(energy.get("boundary_work", 0.0))
    if "balance_error" in energy:
        err = float(energy["balance_error"])
        out["energy_balance_error"] = err
        scale = max(abs(out["boundary_work"]) if np.isfinite(out["boundary_work"]) else 0.0,
                    out["elastic_energy"] if np.isfinite(out["elastic_energy"]) else 0.0)
        out["energy_balance_relative"] = err / scale if scale > 0 else nan
    return {k: float(v) for k, v in out.items()}
