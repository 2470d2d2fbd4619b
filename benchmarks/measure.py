"""Timings of the local measures on a synthetic 18000-pentagon specimen.

Usage: python benchmarks/measure.py [--particles 18000] [--repeats 7] [--json PATH]
       python benchmarks/measure.py --accuracy [--json PATH]
       python benchmarks/measure.py --run-analysis [--particles 18000] [--frames 8] [--run DIR]

``--run-analysis`` times the whole run analysis (``RunAnalysis.compute``: detection
at every frame, masks, every local measure) per frame, on a synthetic X-banded
specimen with an outline and contacts (target: 1 s per frame at 18000
particles), with the optional parts switched off one by one; ``--run DIR``
times it on a real run directory instead (the main job: 150 frames in 30 s).
Wall and CPU times are both printed, with the load average: on a shared machine
the CPU time is the one to compare.

``--accuracy`` instead tabulates the raster void ratio's error against exact
clipping as a function of resolution (the table in docs/local-measures.md).

Each row is the median wall time of ``--repeats`` calls after one warm-up call
(which also compiles or loads the numba kernels). Targets are those of issue 4.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import numpy as np

import dembench.measure as dm
from dembench.frame import Frame
from dembench.geometry import world_vertices
from dembench.measure import synthetic as sy
from dembench.measure.kinematics import _gradient_array


def timed(fn, repeats):
    fn()
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t0)
    return float(np.median(samples)), float(np.min(samples))


def band_mask_polygon(x, d, angle_deg=55.0, width=10.0):
    c = 0.5 * (x.min(axis=0) + x.max(axis=0))
    a = np.radians(angle_deg)
    t, n = np.array([np.cos(a), np.sin(a)]), np.array([-np.sin(a), np.cos(a)])
    half = 0.35 * np.ptp(x[:, 0]) / np.cos(a)
    return np.array([c - half * t - 0.5 * width * d * n, c + half * t - 0.5 * width * d * n,
                     c + half * t + 0.5 * width * d * n, c - half * t + 0.5 * width * d * n])


def accuracy(args):
    """Raster minus exact void ratio over band masks of a 4000-pentagon specimen, by resolution."""
    shapes, x, ang = sy.pentagon_packing(4000, diameter=1e-3, seed=2)
    d = shapes.mean_diameter
    lv, nv, si = shapes.local_vertices, shapes.n_vertices, shapes.shape_index
    rng = np.random.default_rng(5)
    c0 = 0.5 * (x.min(axis=0) + x.max(axis=0))
    masks = []
    for _ in range(12):
        a = np.radians(rng.uniform(40.0, 70.0)) * rng.choice([-1.0, 1.0])
        t, n = np.array([np.cos(a), np.sin(a)]), np.array([-np.sin(a), np.cos(a)])
        c = c0 + rng.uniform(-5, 5, 2) * d
        hl, hw = rng.uniform(8, 14) * d, rng.uniform(3, 6) * d
        masks.append(np.array([c - hl * t - hw * n, c + hl * t - hw * n, c + hl * t + hw * n, c - hl * t + hw * n]))
    exact = dm.exact_void_ratio(x, ang, si, lv, nv, masks).void_ratio.values
    rows = []
    print(f"raster vs exact void ratio, {len(masks)} band masks of 200-700 particles, e ~ {exact.mean():.3f}")
    print(f"{'px/diameter':>11} {'px/particle':>11} {'mean |de|':>10} {'max |de|':>10} {'mean |de|/e':>11} {'time/mask':>10}")
    for ppd in (4.0, 8.0, 12.0, 18.0, 25.0, 36.0, 50.0, 71.0, 100.0):
        t0 = time.perf_counter()
        r = dm.raster_void_ratio(x, ang, si, lv, nv, masks, pixels_per_diameter=ppd).void_ratio.values
        el = (time.perf_counter() - t0) / len(masks)
        err = np.abs(r - exact)
        row = dict(pixels_per_diameter=ppd, pixels_per_particle=np.pi / 4 * ppd ** 2,
                   mean_abs_error=float(err.mean()), max_abs_error=float(err.max()),
                   mean_rel_error=float((err / exact).mean()), seconds_per_mask=el)
        rows.append(row)
        print(f"{ppd:11.0f} {row['pixels_per_particle']:11.0f} {row['mean_abs_error']:10.2e} "
              f"{row['max_abs_error']:10.2e} {row['mean_rel_error']:11.2e} {el * 1e3:8.1f}ms")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"accuracy": rows, "exact_void_ratios": exact.tolist()}, f, indent=2)
    return rows


def synthetic_run(n, n_frames, seed=0):
    """An X-banded synthetic trajectory of n pentagons with outline and contacts (in memory)."""
    from scipy.spatial import cKDTree

    from dembench.measure.trajectory import make_trajectory

    shapes, X, A = sy.pentagon_packing(n, diameter=1e-3, seed=seed)
    d = shapes.mean_diameter
    c, width = X.mean(axis=0), 8.0 * d
    ol0 = sy.particle_outline(shapes, X, A, 0.5 * d)
    pairs = cKDTree(X).query_pairs(1.25 * d, output_type="ndarray")
    rng = np.random.default_rng(seed)
    frames = []
    for k, s in enumerate(np.linspace(0.0, 0.3, n_frames) * width):
        u, rot = sy.conjugate_x(X, c, np.radians(55.0), width, s)
        uo, _ = sy.conjugate_x(ol0, c, np.radians(55.0), width, s)
        x = X + u
        b = x[pairs[:, 1]] - x[pairs[:, 0]]
        nrm = b / np.hypot(*b.T)[:, None]
        frames.append(Frame(time=float(k), positions=x, angles=A + rot, boundary=ol0 + uo,
                            contact_i=pairs[:, 0], contact_j=pairs[:, 1],
                            contact_point=x[pairs[:, 0]] + 0.5 * b, contact_normal=nrm,
                            contact_force=nrm * rng.uniform(0.5, 1.5, (len(b), 1)),
                            contact_overlap=np.zeros(len(b))))
    return make_trajectory(shapes, frames), None


def run_analysis(args):
    """Per-frame cost of the run analysis, whole and with optional parts off."""
    from dembench.measure.analysis import RunAnalysis

    if args.run:
        from dembench.io import open_series, open_trajectory

        traj = open_trajectory(os.path.join(args.run, "trajectory.nc"))
        series = open_series(os.path.join(args.run, "global.nc"))
        label = f"run {args.run}"
    else:
        t0 = time.perf_counter()
        traj, series = synthetic_run(args.particles, args.frames)
        label = f"synthetic X, {args.particles} particles (setup {time.perf_counter() - t0:.0f} s)"
    nf, n = traj.sizes["frame"], traj.sizes["particle"]
    warm = RunAnalysis(exact_every=1)
    t0, c0 = time.perf_counter(), time.process_time()
    warm.compute(traj.isel(frame=slice(0, 2)), None if series is None else series.isel(frame=slice(0, 2)))
    first = (time.perf_counter() - t0, time.process_time() - c0)
    cases = [("defaults (exact clipping every 10th frame, fabric on)", {}),
             ("exact clipping every frame", dict(exact_every=1)),
             ("no exact clipping", dict(exact_every=0)),
             ("no exact clipping, no fabric", dict(exact_every=0, fabric=False))]
    rows = []
    print(f"run analysis: {label}, {nf} frames, numba threads {__import__('numba').get_num_threads()}, "
          f"load {os.getloadavg()[0]:.1f}; first call (2 frames, loads or compiles kernels): "
          f"wall {first[0]:.1f} s, CPU {first[1]:.1f} s")
    print(f"{'case':<56} {'wall/frame':>10} {'CPU/frame':>10} {'detect CPU':>10} {'total wall':>10}")
    for name, opts in cases:
        t0, c0 = time.perf_counter(), time.process_time()
        loc = RunAnalysis(**opts).compute(traj, series)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        row = dict(case=name, frames=nf, particles=n, wall_s=wall, cpu_s=cpu,
                   wall_per_frame_s=wall / nf, cpu_per_frame_s=cpu / nf,
                   detection_cpu_s=float(loc.attrs["cpu_detection_s"]),
                   measures_cpu_s=float(loc.attrs["cpu_measures_s"]), load=os.getloadavg()[0])
        rows.append(row)
        print(f"{name:<56} {wall / nf:9.3f}s {cpu / nf:9.3f}s {row['detection_cpu_s'] / nf:9.3f}s "
              f"{wall:9.1f}s")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"run_analysis": rows, "first_call_wall_cpu_s": first}, f, indent=2)
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--particles", type=int, default=18000)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--pixels-per-particle", type=float, default=1000.0)
    ap.add_argument("--json", type=str, default=None)
    ap.add_argument("--accuracy", action="store_true")
    ap.add_argument("--run-analysis", action="store_true")
    ap.add_argument("--frames", type=int, default=8)
    ap.add_argument("--run", type=str, default=None)
    args = ap.parse_args(argv)
    if args.accuracy:
        return accuracy(args)
    if args.run_analysis or args.run:
        return run_analysis(args)

    t0 = time.perf_counter()
    shapes, x, ang = sy.pentagon_packing(args.particles, diameter=1e-3, seed=0)
    setup = time.perf_counter() - t0
    d = shapes.mean_diameter
    rng = np.random.default_rng(1)
    v = x @ np.array([[0.0, 1.0], [0.0, 0.0]]).T + rng.normal(scale=1e-3 * d, size=x.shape)
    lv, nv, si = shapes.local_vertices, shapes.n_vertices, shapes.shape_index
    ppd = float(np.sqrt(4.0 * args.pixels_per_particle / np.pi))
    mask = band_mask_polygon(x, d)
    lo, hi = x.min(axis=0), x.max(axis=0)
    whole = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])

    # 4 per particle: on this lattice-like packing, multiples of 3 give coinciding triangles
    sized = dm.sized_triangles(x, size=2.0, particle_diameter=d, per_particle=4)
    tri = sized.triangles
    dela = dm.delaunay_triangles(x).triangles
    verts = world_vertices(lv, nv, si, x, ang)
    crossing = int(np.sum(~dm.points_in_polygon(verts.reshape(-1, 2), mask).reshape(len(x), -1).all(axis=1)
                          & dm.points_in_polygon(verts.reshape(-1, 2), mask).reshape(len(x), -1).any(axis=1)))

    rows = []

    def row(name, fn, target=None, note=""):
        med, best = timed(fn, args.repeats)
        rows.append(dict(name=name, median_s=med, min_s=best, target_s=target,
                         ok=None if target is None else med <= target, note=note))

    row(f"velocity gradient kernel, {len(tri)} triangles", lambda: _gradient_array(x, v, tri), 0.020)
    row(f"velocity_gradient() public call, {len(tri)} triangles",
        lambda: dm.velocity_gradient(x, v, tri), 0.020, "validation + xarray wrapping")
    row(f"velocity gradient kernel, {len(dela)} Delaunay triangles", lambda: _gradient_array(x, v, dela))
    row("decompose() of all triangles", lambda: dm.decompose(_gradient_array(x, v, tri)))
    row("delaunay_triangles() (rebuild per frame)", lambda: dm.delaunay_triangles(x))
    row(f"sized_triangles(size=2, per_particle=4) -> {len(tri)}",
        lambda: dm.sized_triangles(x, size=2.0, particle_diameter=d, per_particle=4))
    row("least_squares_gradient(radius=2.5 d)", lambda: dm.least_squares_gradient(x, v, 2.5 * d))
    r = dm.raster_void_ratio(x, ang, si, lv, nv, [mask], pixels_per_diameter=ppd)
    row(f"raster void ratio, band mask, {r.attrs['pixels_per_particle']:.0f} px/particle",
        lambda: dm.raster_void_ratio(x, ang, si, lv, nv, [mask], pixels_per_diameter=ppd), 1.0,
        f"{int(r.solid_pixels[0] + r.void_pixels[0])} pixels")
    r2 = dm.raster_void_ratio(x, ang, si, lv, nv, [whole], pixels_per_diameter=ppd)
    row(f"raster void ratio, whole specimen, {r.attrs['pixels_per_particle']:.0f} px/particle",
        lambda: dm.raster_void_ratio(x, ang, si, lv, nv, [whole], pixels_per_diameter=ppd), 1.0,
        f"{int(r2.solid_pixels[0] + r2.void_pixels[0])} pixels")
    row(f"exact void ratio, band mask ({crossing} particles crossing), pairwise overlaps",
        lambda: dm.exact_void_ratio(x, ang, si, lv, nv, [mask]), 1.0)
    row("exact void ratio, band mask, union of pieces",
        lambda: dm.exact_void_ratio(x, ang, si, lv, nv, [mask], overlaps="union"))
    row("exact void ratio, whole specimen, pairwise overlaps",
        lambda: dm.exact_void_ratio(x, ang, si, lv, nv, [whole]))
    m = dm.Mask.from_polygon(mask, x, name="band")
    fr = [Frame(time=0.0, positions=x, angles=ang, velocities=v)]
    lm = dm.LocalMeasures(m, void_method="raster", pixels_per_diameter=ppd, specimen=None)
    row("LocalMeasures, one frame (Delaunay, raster, no contacts)", lambda: lm.run_frames(shapes, fr))

    ex = dm.exact_void_ratio(x, ang, si, lv, nv, [mask])
    info = dict(particles=len(x), mean_diameter_m=d, setup_s=setup, repeats=args.repeats,
                cpu_count=os.cpu_count(), machine=platform.machine(), python=platform.python_version(),
                numba_threads=int(__import__("numba").get_num_threads()),
                band_void_ratio_raster=float(r.void_ratio[0]), band_void_ratio_exact=float(ex.void_ratio[0]))
    w = max(len(rr["name"]) for rr in rows)
    print(f"dembench.measure benchmark: {len(x)} pentagons, d = {d * 1e3:.3f} mm, "
          f"{info['cpu_count']} CPUs, numba threads {info['numba_threads']}, setup {setup:.1f} s")
    print(f"{'case':<{w}}  {'median':>9}  {'min':>9}  {'target':>7}  ok")
    for rr in rows:
        tgt = "" if rr["target_s"] is None else f"{rr['target_s'] * 1e3:.0f} ms"
        ok = "" if rr["ok"] is None else ("yes" if rr["ok"] else "NO")
        print(f"{rr['name']:<{w}}  {rr['median_s'] * 1e3:7.2f}ms  {rr['min_s'] * 1e3:7.2f}ms  {tgt:>7}  {ok}"
              + (f"   ({rr['note']})" if rr["note"] else ""))
    print(f"band void ratio: raster {info['band_void_ratio_raster']:.5f}, exact {info['band_void_ratio_exact']:.5f}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"info": info, "rows": rows}, f, indent=2)
    return rows


if __name__ == "__main__":
    main()
