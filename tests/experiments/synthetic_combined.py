"""A small synthetic combined dataset in the schema of docs/experiments.md, with known answers.

``synthetic_combined()`` builds it (and ``write_synthetic_combined`` writes it as netCDF) for
the tests of the validation, the combine step and the notebook. What is built in:

* the global volumetric-strain curves of every factor value are one curve up to
  ``split_at`` and differ after it by an extra dilation that grows as the size falls
  (``size_effect``) or is largest at delta 0 (``bedding_sweep``);
* the void ratio is eq. (3) of it, (1 + e0)(1 - eps_v) - 1;
* the band void ratio e_s rises to ``e_s_steady`` (+ ``e_s_offsets`` per factor value)
  with AR(1) noise of known statistical inefficiency;
* the peak stress ratio is ``peak_ratio`` (phi = asin((R-1)/(R+1))); the band of slot 0
  (active) forms at 3 % inclined ``inclination`` + 4 deg and turns to ``inclination`` deg
  (time constant 1 % strain), the slot-1 band (inactive) is 20 deg off;
* gamma_s grows linearly after 3 % axial strain at ``shear_rate`` per factor value (2 % scatter
  between replicates).

Replicate r of every factor value shares ``deposit_seed`` r (a blocked design, as
specimens trimmed from one deposit).
"""

from __future__ import annotations

import numpy as np
import xarray as xr

SIZES = (1000, 2000, 4000)
DELTAS = (0.0, 30.0, 60.0, 90.0)


def ar1(rng, n, phi, sd):
    """AR(1) series x_t = phi x_{t-1} + e_t with stationary sd ``sd``."""
    e = rng.normal(0.0, sd * np.sqrt(1 - phi ** 2), n)
    x = np.empty(n)
    x[0] = rng.normal(0.0, sd)
    for t in range(1, n):
        x[t] = phi * x[t - 1] + e[t]
    return x


def synthetic_combined(experiment: str = "size_effect", n_replicates: int = 3, n_frames: int = 121,
                       final_strain: float = 0.24, split_at: float = 0.04, e_s_steady: float = 0.27,
                       e_s_offsets=None, e_s_noise: float = 0.004, replicate_sd: float = 0.002,
                       peak_ratio: float = 3.0, inclination: float = 56.0, shear_rate=None,
                       incomplete=(), seed: int = 0, run_dirs=None) -> xr.Dataset:
    """The dataset (see the module docstring); ``incomplete``: (factor index, replicate) left NaN."""
    rng = np.random.default_rng(seed)
    if experiment == "size_effect":
        factor, values = "size", np.array(SIZES, dtype=np.int64)
        extra = -0.012 * (SIZES[-1] / values) ** 0.5          # smaller dilates more
    elif experiment == "bedding_sweep":
        factor, values = "delta", np.array(DELTAS, dtype=np.float64)
        extra = -0.015 * np.cos(np.radians(values))            # delta 0 dilates most
    else:
        raise ValueError(f"experiment: expected 'size_effect' or 'bedding_sweep', got {experiment!r}")
    nF, nR = values.size, n_replicates
    eps = np.linspace(0.0, final_strain, n_frames)
    offsets = np.zeros(nF) if e_s_offsets is None else np.asarray(e_s_offsets, dtype=float)
    rate = np.linspace(14.0, 6.0, nF) if shear_rate is None else np.asarray(shear_rate, dtype=float)
    base = 0.004 * (eps / 0.01) * np.exp(1 - eps / 0.01) - 0.03 * (1 - np.exp(-eps / 0.025))
    after = np.clip(eps - split_at, 0.0, None)
    shape = (nF, nR, n_frames)
    ev, e, es, sr, gs = (np.empty(shape) for _ in range(5))
    incl = np.full(shape + (2,), np.nan)
    width = np.full(shape + (2,), np.nan)
    det = np.zeros(shape + (2,), dtype=np.int8)
    e0 = 0.17 + rng.normal(0.0, 0.001, (nF, nR))
    for f in range(nF):
        for r in range(nR):
            rep = rng.normal(0.0, 0.0005)
            ev[f, r] = (base + (extra[f] + rep) * (1 - np.exp(-after / 0.02))
                        + ar1(rng, n_frames, 0.5, 2e-4))
            e[f, r] = (1 + e0[f, r]) * (1 - ev[f, r]) - 1
            rise = 1 - np.exp(-eps / 0.02)
            es[f, r] = (e0[f, r] + (e_s_steady + offsets[f] - e0[f, r]) * rise
                        + rng.normal(0.0, replicate_sd) * rise + ar1(rng, n_frames, 0.6, e_s_noise))
            sr[f, r] = (1 + (peak_ratio - 1) * np.clip(eps / 0.03, 0, 1) ** 0.5
                        - 0.6 * np.clip((eps - 0.03) / 0.02, 0, 1) + ar1(rng, n_frames, 0.3, 0.01))
            sr[f, r, np.argmin(np.abs(eps - 0.03))] = peak_ratio
            gs[f, r] = rate[f] * (1 + rng.normal(0.0, 0.02)) * np.clip(eps - 0.03, 0.0, None)
            formed = eps >= 0.03
            det[f, r, formed, 0] = det[f, r, formed, 1] = 1
            rotation = 4.0 * np.exp(-(eps[formed] - 0.03) / 0.01)      # 4 deg steeper at formation
            incl[f, r, formed, 0] = inclination + rotation + rng.normal(0.0, 1.0, formed.sum())
            incl[f, r, formed, 1] = -(inclination - 20.0) + rng.normal(0.0, 1.0, formed.sum())
            width[f, r, formed, 0] = 8.0 + rng.normal(0.0, 0.3, formed.sum())
            width[f, r, formed, 1] = 4.0 + rng.normal(0.0, 0.3, formed.sum())
    complete = np.ones((nF, nR), dtype=bool)
    for f, r in incomplete:
        complete[f, r] = False
        for a in (ev, e, es, sr, gs):
            a[f, r] = np.nan
        incl[f, r] = width[f, r] = np.nan
    dims3 = (factor, "replicate", "axial_strain")
    dims4 = dims3 + ("band",)
    if run_dirs is None:
        run_dirs = np.array([[f"runs/{factor}_{v}_r{r}" for r in range(nR)] for v in values], dtype=object)
    ds = xr.Dataset(
        {
            "volumetric_strain": (dims3, ev, {"units": "1", "long_name": "volumetric strain, compression positive"}),
            "void_ratio": (dims3, e, {"units": "1", "long_name": "void ratio of the specimen region"}),
            "stress_ratio": (dims3, sr, {"units": "1", "long_name": "principal stress ratio sigma1 / sigma3"}),
            "e_s": (dims3, es, {"units": "1", "long_name": "void ratio of the union of the masks"}),
            "e": (dims3, e, {"units": "1", "long_name": "void ratio of the specimen region (raster)"}),
            "gamma_s": (dims3, gs, {"units": "1", "long_name": "accumulated shear of the union of the masks"}),
            "band_inclination": (dims4, incl, {"units": "degree", "long_name": "band inclination from sigma3"}),
            "band_width_d": (dims4, width, {"units": "1", "long_name": "band width in mean diameters"}),
            "band_detected": (dims4, det, {"units": "1", "long_name": "band tracked at this frame"}),
            "formed_axial_strain": ((factor, "replicate", "band"), np.full((nF, nR, 2), 0.03)),
            "band_active": ((factor, "replicate", "band"), np.tile(np.array([1, 0], np.int8), (nF, nR, 1)),
                            {"units": "1", "long_name": "band has masks"}),
            "deposit_seed": ((factor, "replicate"), np.tile(np.arange(nR, dtype=np.int64), (nF, 1))),
            "n_particles": ((factor, "replicate"),
                            np.tile((values if factor == "size" else np.full(nF, 1000))[:, None], (1, nR))),
            "initial_void_ratio": ((factor, "replicate"), e0),
            "complete": ((factor, "replicate"), complete),
            "run_dir": ((factor, "replicate"), np.asarray(run_dirs, dtype=str)),
            "cpu_time": ((factor, "replicate"), np.full((nF, nR), 10.0), {"units": "s"}),
            "wall_time": ((factor, "replicate"), np.full((nF, nR), 12.0), {"units": "s"}),
        },
        coords={factor: values, "replicate": np.arange(nR, dtype=np.int64),
                "axial_strain": ("axial_strain", eps, {"units": "1", "long_name": "axial strain (H0 - H) / H0"}),
                "band": np.arange(2, dtype=np.int64)},
        attrs={"experiment": experiment, "scale": "synthetic", "sigma3": 1e5, "final_axial_strain": final_strain,
               "preset": "synthetic", "dembench_version": "test"},
    )
    return ds


def write_synthetic_combined(path, **kw):
    """synthetic_combined(**kw) written to ``path`` (netCDF4); returns the path."""
    synthetic_combined(**kw).to_netcdf(path)
    return path
