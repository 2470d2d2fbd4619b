"""The paper's experiments: protocol, specimen cache, combine (on small real runs), smoke runs."""

import dataclasses
import hashlib
import json
import multiprocessing
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from small_runs import ROOT, small_cfg

from dembench.experiment import Member, Protocol, cached_specimen, nearest_angle
from dembench.io.combine import combine, open_experiment

PAPER = ROOT / "experiments" / "paper.py"
DATA = ROOT / "tests" / "data"


# --------------------------------------------------------------------------- the protocol

def test_members_are_factor_major_with_the_replicate_fastest_and_seeded_per_replicate():
    p = Protocol("size_effect", (4000, 2000, 1000), 3, seed=10)
    ms = p.members()
    assert [(m.factor, m.replicate, m.deposit_seed) for m in ms[:4]] == \
        [(4000, 0, 10), (4000, 1, 11), (4000, 2, 12), (2000, 0, 10)]
    assert ms[3].name == "size_2000/rep_0" and ms[3].n_particles == 2000
    s = Protocol("bedding_sweep", (0, 15, 90), 2, n_particles=500).members()
    assert [m.name for m in s[:3]] == ["delta_0/rep_0", "delta_0/rep_1", "delta_15/rep_0"]
    assert {m.n_particles for m in s} == {500} and s[-1].delta == 90.0


def test_size_effect_deposit_is_fabricates_and_the_sweeps_holds_every_turned_specimen():
    n, aspect = Protocol("size_effect", (1000, 500), 1).deposit_size()
    assert n == int(np.ceil(1.15 * 1000)) + 20 and aspect == pytest.approx(2.2)
    deltas = (0, 15, 30, 45, 60, 75, 90)
    n, aspect = Protocol("bedding_sweep", deltas, 1, n_particles=1000).deposit_size()
    # naive reference: the corners of a 1 x 2.2 rectangle turned by each angle
    corners = np.array([[-0.5, -1.1], [0.5, -1.1], [0.5, 1.1], [-0.5, 1.1]])
    spans = []
    for d in np.radians(deltas):
        rot = np.array([[np.cos(d), -np.sin(d)], [np.sin(d), np.cos(d)]])
        spans.append(np.ptp(corners @ rot.T, axis=0))
    bw, bh = np.max(spans, axis=0)
    assert aspect == pytest.approx(bh / bw)
    assert n == int(np.ceil(1.15 * bw * bh / 2.2 * 1000)) + 20
    # aligning the bedding turns by up to 10 deg more: the deposit holds those turns too
    n_al, _ = Protocol("bedding_sweep", deltas, 1, n_particles=1000, align_bedding=True).deposit_size()
    n_se, aspect_se = Protocol("size_effect", (1000,), 1, align_bedding=True).deposit_size()
    d = np.radians(10.0)
    assert n_se == int(np.ceil(1.15 * (np.cos(d) + 2.2 * np.sin(d))
                               * (np.sin(d) + 2.2 * np.cos(d)) / 2.2 * 1000)) + 20
    assert aspect_se == pytest.approx((np.sin(d) + 2.2 * np.cos(d)) / (np.cos(d) + 2.2 * np.sin(d)))
    assert n <= n_al < 1.05 * n


@pytest.mark.parametrize("kw, match", [
    (dict(kind="size_effect", factors=(100.5,), replicates=1), "integers"),
    (dict(kind="size_effect", factors=(100,), replicates=0), "replicates"),
    (dict(kind="bedding_sweep", factors=(0, 180), replicates=1, n_particles=100), r"\[0, 180\)"),
    (dict(kind="bedding_sweep", factors=(0,), replicates=1), "n_particles"),
    (dict(kind="biaxial", factors=(0,), replicates=1), "kind"),
    (dict(kind="size_effect", factors=(100,), replicates=1, target_void_ratio=0.0),
     r"target_void_ratio = 0.0: allowed range \(0, 2\)"),
    (dict(kind="size_effect", factors=(100,), replicates=1, void_ratio_tolerance=0.0),
     "void_ratio_tolerance"),
    (dict(kind="size_effect", factors=(100,), replicates=1, void_ratio_slope=-0.1),
     r"void_ratio_slope = -0.1: allowed range \(0, inf\)"),
    (dict(kind="size_effect", factors=(100,), replicates=1, void_ratio_slope=float("inf")),
     r"void_ratio_slope = inf: allowed range \(0, inf\)"),
    (dict(kind="size_effect", factors=(100,), replicates=1,
          consolidation=dict(rattlers="include")),
     r"consolidation.rattlers = 'include': allowed values \('excluded', 'included'\)"),
    (dict(kind="size_effect", factors=(100,), replicates=1, target_void_ratio=0.17,
          consolidation_friction=1.0), r"consolidation_friction = 1.0: allowed range \[0, 1\)"),
    (dict(kind="size_effect", factors=(100,), replicates=1, target_void_ratio=0.17,
          consolidation=dict(rotation="restrained", release_friction=-0.1)),
     r"release_friction = -0.1: allowed range \[0, 1\)"),
    (dict(kind="size_effect", factors=(100,), replicates=1, align_bedding=True,
          bedding_tolerance=2.0), "only the bedding sweep with align_bedding"),
    (dict(kind="bedding_sweep", factors=(0,), replicates=1, n_particles=100,
          bedding_tolerance=2.0), "only the bedding sweep with align_bedding"),
    (dict(kind="bedding_sweep", factors=(0,), replicates=1, n_particles=100, align_bedding=True,
          bedding_tolerance=0.0), r"bedding_tolerance = 0.0: allowed range \(0, 90\)"),
    (dict(kind="bedding_sweep", factors=(0,), replicates=1, n_particles=100, align_bedding=True,
          bedding_tolerance=2.0, bedding_attempts=0), r"bedding_attempts = 0: allowed range integers in \[1, inf\)"),
    (dict(kind="bedding_sweep", factors=(0,), replicates=1, n_particles=100, align_bedding=True,
          bedding_tolerance=2.0, bedding_attempts=2.5), "bedding_attempts = 2.5: allowed range integers"),
])
def test_protocol_refuses_what_cannot_be_an_experiment(kw, match):
    with pytest.raises(ValueError, match=match):
        Protocol(**kw)


def test_digest_changes_with_any_setting_of_the_specimens():
    a = Protocol("size_effect", (200, 100), 2)
    assert a.digest() == Protocol("size_effect", (200, 100), 2).digest()
    for other in (Protocol("size_effect", (200, 100), 2, consolidation_friction=0.1),
                  Protocol("size_effect", (200, 100), 2, pluviation={"max_steps": 10}),
                  Protocol("size_effect", (200, 50), 2),
                  Protocol("size_effect", (200, 100), 2, target_void_ratio=0.173),
                  Protocol("size_effect", (200, 100), 2, target_void_ratio=0.173,
                           void_ratio_tolerance=0.01),
                  Protocol("size_effect", (200, 100), 2, target_void_ratio=0.173,
                           void_ratio_slope=0.09),
                  Protocol("size_effect", (200, 100), 2, align_bedding=True)):
        assert other.digest() != a.digest()
    # left out at its default, so that folders made before the key keep their digest
    assert a.digest() == Protocol("size_effect", (200, 100), 2, align_bedding=False).digest()
    assert a.digest() == Protocol("size_effect", (200, 100), 2, void_ratio_slope=0.09).digest()
    # an aligned size effect turns B and C within A since 2026-12-24: not the specimens of
    # the aligned size effects made before (whose digest had align_bedding alone)
    aligned = Protocol("size_effect", (200, 100), 2, align_bedding=True)
    d = json.loads(json.dumps(dataclasses.asdict(aligned), default=float))
    d["factors"] = list(d["factors"])
    for k in ("void_ratio_slope", "target_void_ratio", "void_ratio_tolerance", "bedding_tolerance",
              "bedding_attempts", "void_ratio_searched", "void_ratio_definition"):
        del d[k]
    d["rattlers"] = "excluded"
    before = hashlib.sha256(json.dumps(d, sort_keys=True, default=float).encode()).hexdigest()
    assert aligned.digest() == hashlib.sha256(json.dumps(dict(d, aligned_within_a=True),
                                                         sort_keys=True, default=float
                                                         ).encode()).hexdigest() != before
    sweep = dict(kind="bedding_sweep", factors=(0, 45), replicates=1, n_particles=100,
                 align_bedding=True)
    assert Protocol(**sweep).digest() == Protocol(**sweep, bedding_attempts=5).digest()
    assert len({Protocol(**sweep).digest(), Protocol(**sweep, bedding_tolerance=2.0).digest(),
                Protocol(**sweep, bedding_tolerance=2.0, bedding_attempts=2).digest()}) == 3
    # a restrained consolidation searches e0 on its release friction, which the digest says
    held = Protocol("size_effect", (200,), 1, target_void_ratio=0.17,
                    consolidation={"rotation": "restrained"})
    assert held.searched_friction == "release_friction" and a.searched_friction == "friction"
    d = json.loads(json.dumps(dataclasses.asdict(held), default=float))
    d["factors"] = list(d["factors"])
    del d["align_bedding"], d["bedding_tolerance"], d["bedding_attempts"], d["void_ratio_slope"]
    del d["void_ratio_searched"], d["void_ratio_definition"]
    # e0 on the interior definition is another protocol; the outline, its default, is left out
    interior = Protocol("size_effect", (200,), 1, target_void_ratio=0.17,
                        consolidation={"rotation": "restrained"}, void_ratio_definition="interior")
    assert interior.digest() != held.digest()
    assert held.digest() == Protocol("size_effect", (200,), 1, target_void_ratio=0.17,
                                     consolidation={"rotation": "restrained"},
                                     void_ratio_definition="outline").digest()
    with pytest.raises(ValueError, match=r"void_ratio_definition = 'box': allowed values "
                                         r"\('outline', 'interior'\)"):
        Protocol("size_effect", (200,), 1, void_ratio_definition="box")
    # ... unless told to search the spring stage's (compaction) friction: another protocol
    spring = Protocol("size_effect", (200,), 1, target_void_ratio=0.17,
                      consolidation={"rotation": "restrained"}, void_ratio_searched="friction")
    assert spring.searched_friction == "friction" and spring.digest() != held.digest()
    with pytest.raises(ValueError, match=r"void_ratio_searched = 'release_friction': only a "
                                         r"restrained consolidation"):
        Protocol("size_effect", (200,), 1, target_void_ratio=0.17,
                 void_ratio_searched="release_friction")
    assert held.digest() != hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()
    d["searched_friction"] = "release_friction"

    def sha(d):
        return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()

    # consolidation counts the rattlers in its stop criterion only when asked: the specimens
    # made before, which it did for, keep the digest they were made with
    counted = Protocol("size_effect", (200,), 1, target_void_ratio=0.17,
                       consolidation={"rotation": "restrained", "rattlers": "included"})
    assert counted.digest() == sha(d) != held.digest()
    # the digest this protocol had before the option (dembench at ed3d9d1, 2026-12-23)
    assert counted.digest() == "97e396ed8836d0ce2f0a96da1793152779406ffe368ef9b9b5339c8656f9f374"
    assert held.digest() == sha(dict(d, rattlers="excluded")) == Protocol(
        "size_effect", (200,), 1, target_void_ratio=0.17,
        consolidation={"rotation": "restrained", "rattlers": "excluded"}).digest()
    assert len({Protocol("size_effect", (200, 100), 2, target_void_ratio=t,
                         void_ratio_tolerance=tol).digest()
                for t in (0.17, 0.173) for tol in (0.005, 0.01)}) == 4


def test_the_trimmed_specimen_is_turned_by_delta_or_aligned_with_it():
    from dembench.experiment import MAX_BEDDING_CORRECTION, largest_turn_inside, trimmed_specimen
    from dembench.specimen import Specimen, rotate, trim, trim_at_bedding

    dep = Specimen.load(DATA / "specimen_200.nc")
    for align in (False, True):
        sweep = Protocol("bedding_sweep", (0, 60), 1, n_particles=80, align_bedding=align)
        size = Protocol("size_effect", (120, 60), 1, align_bedding=align)
        for member in sweep.members():
            expected = (trim_at_bedding(dep, member.delta, 80, 2.2, MAX_BEDDING_CORRECTION)
                        if align else trim(rotate(dep, member.delta), 80, 2.2))
            np.testing.assert_array_equal(trimmed_specimen(sweep, member, dep).positions,
                                          expected.positions)
        a = trim_at_bedding(dep, 0.0, 120, 2.2, MAX_BEDDING_CORRECTION) if align \
            else trim(dep, 120, 2.2)
        big, small = size.members()
        np.testing.assert_array_equal(trimmed_specimen(size, big, dep).positions, a.positions)
        b = trimmed_specimen(size, small, dep)
        if not align:
            np.testing.assert_array_equal(b.positions, trim(a, 60, 2.2).positions)  # B out of A
        else:
            # turned within A (no more than keeps it inside), so that its own fabric points at delta
            limit = largest_turn_inside(a, 60, 2.2, MAX_BEDDING_CORRECTION)
            assert 0.0 <= limit <= MAX_BEDDING_CORRECTION
            np.testing.assert_array_equal(
                b.positions, trim_at_bedding(a, 0.0, 60, 2.2, limit, source_delta=0.0).positions)
            assert abs(b.attrs["bedding_correction"]) <= limit


def _turned(positions, pivot, degrees):
    """positions turned by ``degrees`` about ``pivot``, as dembench.specimen.rotate does."""
    t = np.radians(degrees)
    rot = np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
    return (positions - pivot) @ rot.T + pivot


def _box_centre(specimen):
    return 0.5 * (specimen.box[:2] + specimen.box[2:])


def assert_part_of(cut, parent):
    """``cut``'s particles, turned back by its bedding_correction about ``parent``'s centre
    (its turn within the parent), each lie on one of ``parent``'s."""
    from scipy.spatial import cKDTree

    back = _turned(cut.positions, _box_centre(parent), -cut.attrs["bedding_correction"])
    gap, _ = cKDTree(parent.positions).query(back)
    assert gap.max() < 1e-12, gap.max()


def test_aligned_b_and_c_are_whole_rectangles_of_the_deposit_inside_a():
    """B and C of an aligned size effect are parts of A, turned within A so that their own
    long axes point nearer delta, and each is the whole content of its rectangle: no corner
    reaches beyond A, which would leave it short of the deposit's particles there."""
    from dembench.experiment import _check_inside, largest_turn_inside, trimmed_specimen
    from dembench.geometry import nearest_angle
    from dembench.specimen import Specimen, rotate, trim

    dep = Specimen.load(DATA / "specimen_200.nc")
    for delta in (0.0, 30.0):
        size = Protocol("size_effect", (150, 75, 40), 1, delta=delta, align_bedding=True)
        big, *smaller = size.members()
        a = trimmed_specimen(size, big, dep)
        # every deposit particle in A's frame (A is the deposit turned by delta + A's correction)
        everything = rotate(dep, delta + a.attrs["bedding_correction"]).positions
        for m in smaller:
            cut = trimmed_specimen(size, m, dep)
            assert cut.n == m.n_particles and cut.attrs["parent_bedding_correction"] == \
                a.attrs["bedding_correction"]
            assert_part_of(cut, a)
            mine = _turned(everything, _box_centre(a), cut.attrs["bedding_correction"])
            d = np.abs(mine - _box_centre(cut))
            inside = np.maximum(d[:, 0], d[:, 1] / 2.2) <= cut.attrs["trim_half_width"] * (1 + 1e-12)
            assert inside.sum() == cut.n
            off = lambda s: abs(nearest_angle(s.orientation_fabric()[0], delta) - delta)  # noqa: E731
            assert off(cut) <= off(trim(a, m.n_particles, 2.2)) + 1e-12
    # a turn that takes a corner out of A is refused, naming the sizes
    a = trimmed_specimen(Protocol("size_effect", (150, 75), 1, align_bedding=True),
                         Protocol("size_effect", (150, 75), 1, align_bedding=True).members()[0], dep)
    assert largest_turn_inside(a, 75, 2.2, 20.0) < 20.0
    turned = rotate(a, 20.0)
    wide = trim(turned, 75, 2.2, center=turned.positions.mean(axis=0))
    wide.attrs["bedding_correction"] = 20.0
    with pytest.raises(ValueError, match=r"a cut of 75 turned by 20 deg reaches outside the "
                                         r"150-particle specimen"):
        _check_inside(wide, a, 2.2)


def test_a_further_cut_is_another_specimen_of_the_deposit_at_the_same_bedding():
    from dembench.experiment import RECUT_SHIFT, trimmed_specimen
    from dembench.specimen import Specimen, rotate, trim

    dep = Specimen.load(DATA / "specimen_200.nc")
    sweep = Protocol("bedding_sweep", (60,), 1, n_particles=40, align_bedding=True,
                     bedding_tolerance=2.0, bedding_attempts=3)
    assert [sweep.recut_shift(k) for k in range(5)] == \
        [0.0, RECUT_SHIFT, -RECUT_SHIFT, 2 * RECUT_SHIFT, -2 * RECUT_SHIFT]
    member = sweep.members()[0]
    cuts = [trimmed_specimen(sweep, member, dep, k) for k in range(3)]
    # the first is the one a protocol without the tolerance cuts, bit for bit
    plain = Protocol("bedding_sweep", (60,), 1, n_particles=40, align_bedding=True)
    np.testing.assert_array_equal(trimmed_specimen(plain, member, dep).positions, cuts[0].positions)
    width = 2.0 * cuts[0].attrs["trim_half_width"]
    for k, cut in enumerate(cuts):
        # moved across its width (the turned frame's x) by the shift, turned as recorded
        turned = rotate(dep, 60.0 + cut.attrs["bedding_correction"])
        centre = turned.positions.mean(axis=0) + [sweep.recut_shift(k) * width, 0.0]
        np.testing.assert_array_equal(trim(turned, 40, 2.2, center=centre).positions, cut.positions)
        assert cut.attrs.get("cut_offset", 0.0) == pytest.approx(sweep.recut_shift(k) * width)
    # other particles: a move of a quarter of the width renews about a quarter of them
    def keys(cut):
        return {tuple(np.round(p, 9)) for p in rotate(cut, -60.0 - cut.attrs["bedding_correction"]).positions}
    for a, b in ((0, 1), (0, 2), (1, 2)):
        # compare in the deposit's frame: turn each cut back by its own turn
        shared = len(keys(cuts[a]) & keys(cuts[b])) / 40
        assert shared < 0.9, (a, b, shared)


@pytest.mark.heavy
def test_a_member_cut_again_after_missing_the_bedding_keeps_the_nearest_and_resumes(tmp_path):
    from dembench import experiment
    from dembench.experiment import member_specimen
    from dembench.specimen import Specimen

    short = dict(tolerance=0.05, kinetic_tolerance=1e-3, max_steps=30000)
    rain = {"gravity": 5000.0, "max_steps": 60000}
    # 0.001 deg: no cut meets it, so every cut is made and the nearest is kept
    sweep = Protocol("bedding_sweep", (30,), 1, n_particles=60, seed=4, align_bedding=True,
                     bedding_tolerance=0.001, bedding_attempts=2, pluviation=rain,
                     consolidation=short)
    member = sweep.members()[0]
    # killed in its second cut: the next maker resumes from the first cut's checkpoints
    real, calls = experiment._consolidated, []

    def dies_in_the_second(protocol, member, cut, work, progress):
        calls.append(Path(work).name)
        if Path(work).name == "cut_1" and len(calls) == 2:
            raise KeyboardInterrupt
        return real(protocol, member, cut, work, progress)

    experiment._consolidated = dies_in_the_second
    try:
        with pytest.raises(KeyboardInterrupt):
            member_specimen(sweep, member, tmp_path / "killed")
        with pytest.warns(UserWarning, match=r"delta_30_rep_0\.nc: the long axes point \d+\.\d+ deg "
                                             r"from delta in the nearest of 2 cut\(s\), more than "
                                             r"bedding_tolerance 0\.001"):
            resumed = Specimen.load(member_specimen(sweep, member, tmp_path / "killed"))
    finally:
        experiment._consolidated = real
    shutil.copytree(tmp_path / "killed" / "deposits", tmp_path / "whole" / "deposits")
    with pytest.warns(UserWarning, match="nearest of 2 cut"):
        whole = Specimen.load(member_specimen(sweep, member, tmp_path / "whole"))
    np.testing.assert_array_equal(resumed.positions, whole.positions)
    np.testing.assert_array_equal(resumed.angles, whole.angles)
    a = whole.attrs
    deviations = [float(x) for x in a["bedding_cut_deviations"].split(",")]
    assert a["bedding_cuts"] == 2 and len(deviations) == 2
    assert abs(a["delta_measured"] - 30.0) == pytest.approx(min(deviations), abs=1e-4)
    assert resumed.attrs["bedding_cut_deviations"] == a["bedding_cut_deviations"]
    # the first cut is the one a protocol without the tolerance makes, bit for bit
    once = Protocol("bedding_sweep", (30,), 1, n_particles=60, seed=4, align_bedding=True,
                    pluviation=rain, consolidation=short)
    assert once.deposit_size() != sweep.deposit_size()             # the sweep's holds the moves
    first = real(once, member, experiment.trimmed_specimen(sweep, member, Specimen.load(
        next((tmp_path / "whole" / "deposits").glob("*.nc")))), tmp_path / "first", None)
    assert abs(first.attrs["delta_measured"] - 30.0) == pytest.approx(deviations[0], abs=1e-4)
    if deviations[0] <= deviations[1]:
        np.testing.assert_array_equal(first.positions, whole.positions)


def test_nearest_angle_writes_a_direction_next_to_the_nominal_one():
    assert nearest_angle(179.0, 0.0) == pytest.approx(-1.0)
    assert nearest_angle(1.0, 90.0) == pytest.approx(1.0)      # 89 deg away, not 91
    assert nearest_angle(0.5, 179.0) == pytest.approx(180.5)
    assert nearest_angle(89.0, 90.0) == pytest.approx(89.0)
    assert nearest_angle(44.0, 45.0) == pytest.approx(44.0)


def _make_slowly(path, digest, marker):
    from dembench.specimen import Specimen

    def make(progress_folder):
        with open(marker, "a") as fh:
            fh.write("made\n")
        time.sleep(1.0)
        return Specimen.load(DATA / "specimen_200.nc")

    sp = cached_specimen(path, make, digest)
    return sp.n


def test_cached_specimen_is_made_once_by_concurrent_jobs_and_refused_with_other_settings(tmp_path):
    path, marker = tmp_path / "s" / "a.nc", tmp_path / "made.txt"
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(3) as pool:
        ns = pool.starmap(_make_slowly, [(path, "d1", marker)] * 3)
    assert ns == [200, 200, 200]
    assert marker.read_text().count("made") == 1
    assert not list(path.parent.glob("*.tmp"))
    with pytest.raises(ValueError, match="other settings"):
        cached_specimen(path, lambda progress_folder: None, "d2")


def test_cached_specimen_gives_a_killed_makers_progress_to_the_next_and_then_removes_it(tmp_path):
    from dembench.specimen import Specimen

    path, seen = tmp_path / "a.nc", []

    def make(progress_folder):
        seen.append(progress_folder.exists())
        progress_folder.mkdir(exist_ok=True)
        (progress_folder / "checkpoint.npz").write_bytes(b"stage")
        if len(seen) == 1:
            raise KeyboardInterrupt          # killed while making
        return Specimen.load(DATA / "specimen_200.nc")

    with pytest.raises(KeyboardInterrupt):
        cached_specimen(path, make, "d1")
    assert not path.exists() and (tmp_path / "a.nc.progress" / "checkpoint.npz").exists()
    sp = cached_specimen(path, make, "d1")
    assert seen == [False, True] and sp.attrs["made_resumed"] == 1
    assert not (tmp_path / "a.nc.progress").exists()
    assert Specimen.load(path).attrs["made_resumed"] == 1


# --------------------------------------------------------------------------- combine

@pytest.fixture(scope="module")
def small_members(tmp_path_factory):
    """Three finished small runs (one analysed) and one unfinished, as size-effect members."""
    import biaxial

    root = tmp_path_factory.mktemp("members")
    runs = {}
    for name, specimen, analysis in (("a", "specimen_200.nc", True),
                                     ("b", "specimen_200_seed1.nc", False),
                                     ("c", "specimen_200_seed2.nc", False)):
        cfg = small_cfg(specimen__path=str(DATA / specimen), output__analysis=analysis,
                        final_axial_strain=0.004, n_frames=4)
        biaxial.run_experiment(cfg, root / name)
        runs[name] = root / name
    shutil.copytree(runs["c"], root / "d")
    st = json.loads((root / "d" / "status.json").read_text())
    st["done"] = False
    (root / "d" / "status.json").write_text(json.dumps(st))
    runs["d"] = root / "d"
    members = [(Member("size_effect", 200, 0, 0, 200, 0.0), runs["a"]),
               (Member("size_effect", 200, 1, 1, 200, 0.0), runs["b"]),
               (Member("size_effect", 100, 1, 2, 100, 0.0), runs["c"]),
               (Member("size_effect", 100, 0, 3, 100, 0.0), runs["d"])]
    return members


def test_combine_holds_every_members_own_values_and_nan_for_an_unfinished_one(small_members,
                                                                             tmp_path):
    from dembench.io import open_series

    out = tmp_path / "combined.nc"
    ds = combine(small_members, "size_effect", out, attrs={"scale": "test"})
    assert list(ds["size"].values) == [100, 200] and ds["size"].dtype == np.int64
    assert list(ds["replicate"].values) == [0, 1]
    assert ds["void_ratio"].dims == ("size", "replicate", "axial_strain")
    for m, run in small_members[:3]:
        sel = dict(size=m.factor, replicate=m.replicate)
        with open_series(run / "global.nc") as g:
            for name in ("void_ratio", "volumetric_strain", "stress_ratio", "step"):
                np.testing.assert_array_equal(ds[name].sel(sel).values, g[name].values,
                                              err_msg=name)
            np.testing.assert_array_equal(ds["member_axial_strain"].sel(sel).values,
                                          g["axial_strain"].values)
            assert ds["initial_void_ratio"].sel(sel) == g["void_ratio"].values[0]
            assert ds["initial_void_ratio_interior"].sel(sel) == g["void_ratio_interior"].values[0]
        st = json.loads((run / "status.json").read_text())
        assert ds["cpu_time"].sel(sel) == st["cpu_time"]
        assert bool(ds["complete"].sel(sel))
        assert ds["run_dir"].sel(sel).item() == str(run)
        assert ds["deposit_seed"].sel(sel) == m.deposit_seed
        # specimens made before these attributes: the cut's fabric unknown, the turn delta's own
        assert np.isnan(ds["delta_trimmed"].sel(sel)) and ds["bedding_correction"].sel(sel) == 0.0
    # the frames of one protocol: the coordinate is their median, members agree closely
    eps = np.stack([ds["member_axial_strain"].sel(size=m.factor, replicate=m.replicate).values
                    for m, _ in small_members[:3]])
    np.testing.assert_array_equal(ds["axial_strain"].values, np.median(eps, axis=0))
    assert ds.attrs["axial_strain_spread"] == pytest.approx(np.max(np.abs(eps - np.median(
        eps, axis=0))))
    assert ds.attrs["axial_strain_spread"] < 0.05 * np.diff(ds["axial_strain"].values).min()
    # the unfinished member: NaN everywhere it was measured, its plan kept
    d = dict(size=100, replicate=0)
    assert not bool(ds["complete"].sel(d))
    for name in ("void_ratio", "stress_ratio", "e", "band_inclination", "cpu_time"):
        assert np.isnan(ds[name].sel(d).values).all(), name
    assert ds["deposit_seed"].sel(d) == 3
    assert ds.attrs["members_complete"] == 3 and ds.attrs["scale"] == "test"
    assert ds["void_ratio"].attrs["units"] == "1"
    assert not list(tmp_path.glob("*.tmp"))


def test_combine_carries_the_local_measures_per_frame_and_per_band(small_members, tmp_path):
    ds = combine(small_members, "size_effect")
    m, run = small_members[0]
    sel = dict(size=m.factor, replicate=m.replicate)
    with xr.open_dataset(run / "local.nc") as loc:
        np.testing.assert_array_equal(ds["e"].sel(sel).values, loc["e"].values)
        nb = loc.sizes["band"]
        assert list(ds["band_label"].values[:nb]) == [str(b) for b in loc["band"].values]
        for name in ("band_inclination", "band_width_d"):
            np.testing.assert_array_equal(ds[name].sel(sel).values[:, :nb], loc[name].values)
        np.testing.assert_array_equal(ds["band_centre_x"].sel(sel).values[:, :nb],
                                      loc["band_centre"].values[..., 0])
        np.testing.assert_array_equal(ds["band_active"].sel(sel).values[:nb],
                                      loc["band_active"].values)
    assert ds["band_inclination"].dims == ("size", "replicate", "axial_strain", "band")
    assert ds["band_active"].dims == ("size", "replicate", "band")
    # the member run without analysis has no local measures: NaN
    assert np.isnan(ds["e"].sel(size=200, replicate=1).values).all()


def test_open_experiment_gives_back_what_combine_wrote(small_members, tmp_path):
    import dembench

    ds = combine(small_members, "size_effect", tmp_path / "combined.nc")
    again = dembench.open_experiment(tmp_path)          # the folder or the file
    xr.testing.assert_identical(again.drop_vars("run_dir"), ds.drop_vars("run_dir"))
    assert list(again["run_dir"].values.ravel()) == list(ds["run_dir"].values.ravel())
    combine(small_members[:2], "size_effect", tmp_path / "combined.nc")   # replaced in place
    assert dembench.open_experiment(tmp_path / "combined.nc").sizes["size"] == 1
    with pytest.raises(FileNotFoundError, match="no combined dataset"):
        dembench.open_experiment(tmp_path / "nothing")


def test_combine_names_the_bedding_sweeps_factor_delta(small_members):
    members = [(Member("bedding_sweep", d, 0, 0, 200, d), run)
               for d, (_, run) in zip((45.0, 0.0), small_members[:2])]
    ds = combine(members, "bedding_sweep")
    assert ds["delta"].dtype == np.float64 and list(ds["delta"].values) == [0.0, 45.0]
    assert ds["stress_ratio"].dims == ("delta", "replicate", "axial_strain")
    with pytest.raises(ValueError, match="same factor and replicate"):
        combine(members + members[:1], "bedding_sweep")


# --------------------------------------------------------------------------- the commands

def test_slurm_launcher_config_composes_single_threaded_jobs():
    from hydra import compose, initialize_config_dir

    import _config
    import paper

    _config.register()
    _config.register_paper()
    paper._register_resolvers()
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("paper", overrides=["experiment=size_effect", "scale=full",
                                          "hydra/launcher=dembench_slurm"],
                      return_hydra_config=True)
    launcher = cfg.hydra.launcher
    assert "SlurmLauncher" in launcher._target_
    assert launcher.cpus_per_task == 1 and "export NUMBA_NUM_THREADS=1" in launcher.setup
    assert list(cfg.experiment.scales.full.factors) == [18000, 9000, 4500]
    assert cfg.material.normal_stiffness == 3e9
    # the fast preset's 1.25 1/s, as the presets' inertial number at the experiment's sigma3
    from omegaconf import OmegaConf

    loading = OmegaConf.to_object(cfg.loading)
    assert loading.axial_strain_rate is None and loading.strain_rate() == 1.25


def test_target_void_ratio_reaches_the_protocol_and_a_bad_one_names_its_key():
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    import _config
    import paper

    _config.register()
    _config.register_paper()
    paper._register_resolvers()

    def protocol(*overrides):
        with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
            cfg = compose("paper", overrides=["experiment=size_effect", "scale=reduced", *overrides])
        return paper.protocol_of(OmegaConf.to_object(cfg))

    assert protocol().target_void_ratio == 0.173                    # the paper's e0 by default
    assert protocol("experiment.target_void_ratio=null").target_void_ratio is None
    assert protocol("scale=smoke").target_void_ratio is None         # the smoke scale: one consolidation
    p = protocol("experiment.target_void_ratio=0.18", "experiment.void_ratio_tolerance=0.004")
    assert (p.target_void_ratio, p.void_ratio_tolerance) == (0.18, 0.004)
    with pytest.raises(_config.ConfigError, match=r"  experiment\.target_void_ratio = 3\.0: allowed"):
        protocol("experiment.target_void_ratio=3")
    # the fabric options reach pluviate and consolidate; at the former protocol's values
    # (the size effect's before 2026-12-24) they stay out of the protocol, so folders made
    # before they existed keep their digest
    former = ("experiment.deposition_friction=0.5", "experiment.align_bedding=false",
              "experiment.consolidation_rotation=free", "experiment.consolidation_friction=0.03",
              "experiment.void_ratio_slope=null", "experiment.release_friction=0.5",
              "experiment.void_ratio_searched=null", "experiment.void_ratio_definition=outline")
    default = protocol(*former)
    assert "friction" not in default.pluviation and "rotation" not in default.consolidation
    assert not default.align_bedding
    now = protocol()           # the bedding sweep's way, from a deposit rained at friction 0.3
    assert now.align_bedding and now.pluviation["friction"] == 0.3
    # e0 on the interior definition: another protocol than the outline's
    assert now.void_ratio_definition == "interior"
    assert protocol("experiment.void_ratio_definition=outline").digest() != now.digest()
    with pytest.raises(_config.ConfigError, match=r"experiment\.void_ratio_definition = 'box': "
                                                  r"allowed values \('outline', 'interior'\)"):
        protocol("experiment.void_ratio_definition=box")
    # the plan (and so the combined dataset) names the definition when e0 is searched on it

    def plan_attrs(*overrides):
        with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
            cfg = compose("paper", overrides=["experiment=size_effect", "scale=reduced", *overrides])
        cfg = OmegaConf.to_object(cfg)
        return paper.plan_record(cfg, paper.protocol_of(cfg))["attrs"]

    assert plan_attrs()["void_ratio_definition"] == "interior"
    for overrides in (("scale=smoke",), ("experiment.target_void_ratio=null",),
                      ("experiment.void_ratio_definition=outline",)):
        assert "void_ratio_definition" not in plan_attrs(*overrides)
    assert now.consolidation == {"rotation": "restrained", "release_friction": 0.3}
    assert now.consolidation_friction == 0.0 and now.searched_friction == "release_friction"
    assert now.void_ratio_slope == 0.09
    spring = protocol("experiment.void_ratio_searched=compaction")
    assert spring.searched_friction == "friction" and spring.digest() != now.digest()
    with pytest.raises(_config.ConfigError, match=r"experiment\.void_ratio_searched = 'spring': "
                                                  r"allowed values \('release', 'compaction', None\)"):
        protocol("experiment.void_ratio_searched=spring")
    with pytest.raises(_config.ConfigError, match=r"experiment\.void_ratio_searched = 'release': only "
                                                  r"a restrained consolidation has a release"):
        protocol("experiment.void_ratio_searched=release", "experiment.consolidation_rotation=free")
    # release_friction joins a restrained protocol when it is not consolidate's 0.5; a scale's
    # own consolidation keys win over the experiment's
    held = protocol(*former, "experiment.consolidation_rotation=restrained")
    assert held.consolidation == {"rotation": "restrained"}
    assert protocol(*former, "experiment.consolidation_rotation=restrained", "experiment.release_friction=0.2",
                    "+experiment.scales.reduced.consolidation.release_friction=0.3"
                    ).consolidation["release_friction"] == 0.3
    with pytest.raises(_config.ConfigError, match=r"  experiment\.release_friction = 1\.5: allowed "
                                                  r"range \[0, 1\)"):
        protocol(*former, "experiment.consolidation_rotation=restrained", "experiment.release_friction=1.5")
    dense = protocol(*former, "experiment.deposition_friction=0", "experiment.consolidation_rotation=restrained")
    assert dense.pluviation["friction"] == 0.0 and dense.consolidation["rotation"] == "restrained"
    assert dense.deposit_digest() != default.deposit_digest() and dense.digest() != default.digest()
    with pytest.raises(_config.ConfigError, match=r"experiment\.consolidation_rotation = 'locked': "
                                                  r"allowed values \('free', 'restrained'\)"):
        protocol("experiment.consolidation_rotation=locked")
    # rattlers left out of consolidation's stop criterion unless the former one is asked for
    assert "rattlers" not in default.consolidation
    assert protocol(*former, "experiment.consolidation_rattlers=included").consolidation == \
        {"rattlers": "included"}
    with pytest.raises(_config.ConfigError, match=r"experiment\.consolidation_rattlers = 'some': "
                                                  r"allowed values \('excluded', 'included'\)"):
        protocol("experiment.consolidation_rattlers=some")
    # the sweep cuts again within 2 deg, up to 3 cuts; its smoke scale once; a bad count names
    # the key where it was set
    sweep = protocol("experiment=bedding_sweep")
    assert (sweep.bedding_tolerance, sweep.bedding_attempts) == (2.0, 3)
    assert sweep.void_ratio_slope == 0.09 and default.void_ratio_slope is None
    assert protocol("experiment=bedding_sweep", "scale=smoke").bedding_attempts == 1
    assert protocol("experiment=bedding_sweep", "experiment.bedding_tolerance=null").digest() != \
        sweep.digest()
    with pytest.raises(_config.ConfigError, match=r"  experiment\.bedding_attempts = 0: allowed"):
        protocol("experiment=bedding_sweep", "experiment.bedding_attempts=0")
    with pytest.raises(_config.ConfigError, match=r"  experiment\.scales\.smoke\.bedding_attempts = "
                                                  r"0: allowed range integers in \[1, inf\)"):
        protocol("experiment=bedding_sweep", "scale=smoke", "experiment.scales.smoke.bedding_attempts=0")
    with pytest.raises(_config.ConfigError, match=r"  experiment\.bedding_tolerance = 2\.0: only the "
                                                  r"bedding sweep with align_bedding"):
        protocol("experiment=bedding_sweep", "experiment.align_bedding=false")
    # the sweep's kind with the size effect's fabrication (a yaml not extending its schema node,
    # or kind changed on the command line) is refused, not run with the wrong deposit
    with pytest.raises(_config.ConfigError, match=r"  experiment\.kind = 'bedding_sweep', experiment\."
                                                  r"fabrication = 'size_effect': the fabrication settings "
                                                  r"are the size_effect experiment's; choose "
                                                  r"experiment=bedding_sweep rather than"):
        protocol("experiment.kind=bedding_sweep")
    with pytest.raises(_config.ConfigError, match=r"experiment\.fabrication = None: the fabrication "
                                                  r"settings are no experiment's"):
        protocol("experiment.fabrication=null")


#: the digests of main on 2026-12-24 (the sweep's since it took the size effect's deposits and
#: release): they key the cached specimen files and the kept runs
#: (data/experiments/size_effect_reduced_d03, bedding_sweep_reduced_d03), so they must not move
#: unless the protocol does
PAPER_DIGESTS = {
    ("size_effect", "full"): "d4aa47db8e6a39d2dc66d26523fe1e5f2b2723ff62b7028d8ca97cb676ff7f41",
    ("size_effect", "medium"): "263fa034f215894a148df0a4387e0a9c72620e089af71f27a6375729aff8dfe6",
    ("size_effect", "reduced"): "76d6753a02023405fa952a519225b71ffd91fb8ea34b0c08be7fc009f421457c",
    ("size_effect", "smoke"): "dfd59a6e71b3cf49f235dd794add260a863a4c55d05961019993b67f8a70c09c",
    ("bedding_sweep", "full"): "f87408c71fd6b083cc117656a83afa54cbf01226ace8ff186cea7169e670f532",
    ("bedding_sweep", "medium"): "c3444f86c1b4f37db9b24bc354a073e2b26e92ca07bb0feeaf4d2a854c9596c0",
    ("bedding_sweep", "reduced"): "e84d7831f2669811b2fc8423f17b38aa82b36455e1a38565f717aab24a2c0bc2",
    ("bedding_sweep", "smoke"): "1ccca0599a8505f285fc0b5db5204b5bc33ec5a62fe77500022d6c612f4e18cf",
}


def test_the_librarys_paper_protocol_is_the_commands_at_every_scale():
    """A notebook's Protocol.paper makes the specimens the Hydra command makes (one digest)."""
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    import _config
    import paper
    from dembench import presets

    _config.register()
    _config.register_paper()
    paper._register_resolvers()
    for kind in ("size_effect", "bedding_sweep"):
        for scale in ("full", "medium", "reduced", "smoke"):
            with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
                cfg = OmegaConf.to_object(compose("paper", overrides=[f"experiment={kind}",
                                                                      f"scale={scale}"]))
            s = cfg.experiment.scales[scale]
            library = Protocol.paper(
                kind, s.factors, s.replicates, n_particles=s.n_particles,
                pluviation=s.pluviation, consolidation=s.consolidation,
                **({} if s.void_ratio_search else {"target_void_ratio": None}),
                **({} if s.bedding_attempts is None else {"bedding_attempts": s.bedding_attempts}))
            command = paper.protocol_of(cfg)
            assert library == command, (kind, scale)
            assert command.digest() == PAPER_DIGESTS[kind, scale], (kind, scale)
        # the config's fabrication keys are the presets' (stated once)
        e = cfg.experiment
        assert {k: getattr(e, k) for k in presets.PaperFabrication.__dataclass_fields__} == \
            vars(presets.PAPER_FABRICATION[kind])
    assert Protocol.paper("size_effect", (800,)).void_ratio_definition == "interior"
    sweep = Protocol.paper("bedding_sweep", (0,), n_particles=200)
    assert (sweep.void_ratio_definition, sweep.bedding_tolerance, sweep.seed) == ("interior", 2.0, 100)
    # a setting the constructor names is passed on; a changed deposit friction reaches the rain
    changed = Protocol.paper("size_effect", (800, 400), 2, deposition_friction=0.0, delta=30.0,
                             consolidation_rattlers="included")
    assert changed.pluviation["friction"] == 0.0 and changed.delta == 30.0
    assert changed.consolidation == {"rotation": "restrained", "release_friction": 0.3,
                                     "rattlers": "included"}
    free = Protocol.paper("size_effect", (800,), consolidation_rotation="free",
                          deposition_friction=0.5)
    assert free.consolidation == {} and "friction" not in free.pluviation
    with pytest.raises(TypeError, match=r"Protocol\.paper: deposit_friction: not a setting; "
                                        r"allowed .*deposition_friction"):
        Protocol.paper("size_effect", (800,), deposit_friction=0.3)
    with pytest.raises(ValueError, match=r"consolidation_rotation = 'locked': allowed values "
                                         r"'free', 'restrained'"):
        Protocol.paper("size_effect", (800,), consolidation_rotation="locked")
    with pytest.raises(ValueError, match=r"kind = 'sweep': allowed values"):
        Protocol.paper("sweep", (0,))
    with pytest.raises(ValueError, match=r"consolidation\.rotation = 'locked': allowed values"):
        Protocol(kind="size_effect", factors=(800,), replicates=1,
                 consolidation={"rotation": "locked"})


def test_the_plans_cpu_time_leaves_out_the_probes_wait():
    """On a loaded machine a step's wall time includes waiting for a core; its CPU time does not."""
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    import _config
    import paper

    _config.register()
    _config.register_paper()
    paper._register_resolvers()
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = OmegaConf.to_object(compose("paper", overrides=["experiment=size_effect", "scale=reduced"]))
    protocol = paper.protocol_of(cfg)
    member = protocol.members()[0]
    quiet = _config.Throughput(n_particles=1500, steps=100, wall=1e-3, cpu=1e-3)
    loaded = _config.Throughput(n_particles=1500, steps=100, wall=2e-3, cpu=1e-3)
    p, q = (paper.member_prediction(cfg, protocol, member, True, t) for t in (quiet, loaded))
    assert p["cpu"] == pytest.approx(p["total"]) and q["total"] > 1.5 * p["total"]
    assert q["cpu"] == pytest.approx(0.5 * q["total"])


def test_dry_run_prints_every_member_and_the_predicted_time(tmp_path):
    r = subprocess.run([sys.executable, str(PAPER), "experiment=bedding_sweep", "scale=reduced",
                        f"dir={tmp_path / 'x'}", "dry_run=true"], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout.count("delta_") == 21 and "predicted" in r.stdout
    assert "wall time with 2 job(s)" in r.stdout
    assert not (tmp_path / "x" / "experiment.json").exists()


def test_a_folder_of_another_protocol_is_refused(tmp_path):
    import paper
    from _config import ConfigError

    rec = {"attrs": {"protocol_sha256": "a", "scale": "smoke"}, "protocol": {}}
    paper.write_plan(tmp_path, rec)
    paper.write_plan(tmp_path, rec)                   # the same experiment: continued
    with pytest.raises(ConfigError, match=r"other settings \(protocol_sha256 differ"):
        paper.write_plan(tmp_path, dict(rec, attrs={"protocol_sha256": "b", "scale": "smoke"}))
    assert json.loads((tmp_path / "experiment.json").read_text())["attrs"]["protocol_sha256"] \
        == "a"


def _run(cmd, timeout):
    """``cmd`` in its own process group; on a timeout the whole group (the driver, the
    launcher's workers, submitit's jobs) is killed before the test fails."""
    p = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    try:
        out, err = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        p.communicate()
        raise
    return subprocess.CompletedProcess(cmd, p.returncode, out, err)


def _members_state(folder):
    return {p.parent.relative_to(folder).as_posix(): json.loads(p.read_text()).get("done")
            for p in Path(folder).glob("*/rep_*/status.json")}


@pytest.mark.heavy
def test_size_effect_smoke_runs_resumes_a_killed_member_and_combines(tmp_path):
    """The smoke size effect: killed while a member runs, then the same command finishes it."""
    folder = tmp_path / "se"
    cmd = [sys.executable, str(PAPER), "experiment=size_effect", "scale=smoke", f"dir={folder}"]
    p = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.PIPE,
                         stderr=subprocess.STDOUT, text=True)
    deadline = time.time() + 2400          # the first member's first frame
    while time.time() < deadline and p.poll() is None:
        if any(done is False for done in _members_state(folder).values()):
            break
        time.sleep(0.2)
    assert p.poll() is None, p.stdout.read()
    os.killpg(p.pid, signal.SIGKILL)
    p.wait()
    started = [k for k, done in _members_state(folder).items() if done is False]
    assert started
    finished = {k: (folder / k / "global.nc").read_bytes()
                for k, done in _members_state(folder).items() if done}
    r = _run(cmd, timeout=2400)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert "predicted" in r.stdout.split("member.index")[0]
    for k in started:
        assert "resumed" in (folder / k / "biaxial.log").read_text()
    for k, data in finished.items():          # the finished members were not run again
        assert (folder / k / "global.nc").read_bytes() == data
    assert not list(folder.glob("*/*.progress"))     # the specimens' checkpoints are gone
    ds = open_experiment(folder)
    assert ds.sizes["size"] == 3 and ds.sizes["replicate"] == 2
    assert bool(ds["complete"].all())
    assert list(ds["n_particles"].sel(replicate=0).values) == [50, 100, 200]
    # B and C are cut out of A (before consolidation, the same particles)
    from dembench.experiment import trimmed_specimen
    from dembench.specimen import Specimen

    plan = json.loads((folder / "experiment.json").read_text())
    protocol = Protocol(**plan["protocol"])
    dep = Specimen.load(next((folder / "deposits").glob("deposit_rep_1_*.nc")))
    raw = {m.n_particles: trimmed_specimen(protocol, m, dep) for m in protocol.members()
           if m.replicate == 1}
    assert_part_of(raw[100], raw[200])                # turned within A by their own corrections
    assert_part_of(raw[50], raw[200])
    # the specimens record their deposit and fabric
    assert (ds["deposit_seed"].values == np.array([[0, 1]] * 3)).all()
    assert np.isfinite(ds["delta_measured"]).all() and ((ds["anisotropy"] >= 0)
                                                        & (ds["anisotropy"] <= 1)).all()
    from dembench.io import open_series

    with open_series(folder / "size_100" / "rep_1" / "global.nc") as g:
        np.testing.assert_array_equal(ds["void_ratio"].sel(size=100, replicate=1).values,
                                      g["void_ratio"].values)
    assert ds["axial_strain"].values[-1] == pytest.approx(0.02, abs=1e-4)
    # the validation, its figures (Figs. 4-6) and the notebook on the smoke outputs
    from test_views import execute_notebook

    r = _run([sys.executable, str(ROOT / "experiments" / "validate.py"),
              str(folder / "combined.nc")], timeout=1200)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    rep = json.loads((folder / "combined_validation.json").read_text())
    assert rep["members_used"] == 6 and len(rep["claims"]) >= 2    # no band at 2 %: no band claims
    figures = {k: [Path(p) for p in v] for k, v in rep["figures"].items()}
    assert [p.name for p in figures["patterns"]] == ["fig4_patterns.png", "fig4_patterns.pdf"]
    assert all(p.stat().st_size > 1000 for v in figures.values() for p in v)
    text = execute_notebook(folder / "combined.nc")
    assert "size_effect at scale smoke" in text and "range across size" in text


@pytest.mark.heavy
def test_bedding_sweep_smoke_through_submitits_local_executor(tmp_path):
    from dembench.specimen import Specimen

    folder = tmp_path / "bs"
    r = _run([sys.executable, str(PAPER), "experiment=bedding_sweep", "scale=smoke",
              f"dir={folder}", "launch.launcher=submitit_local",
              "experiment.scales.smoke.replicates=1"], timeout=2400)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    ds = open_experiment(folder)
    assert list(ds["delta"].values) == [0.0, 45.0, 90.0] and bool(ds["complete"].all())
    assert (folder / ".submitit").is_dir()
    # one deposit for every angle of the replicate
    assert len(list((folder / "deposits").glob("*.nc"))) == 1
    assert ds["band"].size >= 0 and "stress_ratio" in ds
    # the sweep's protocol: each cut turned so that its long axes point at delta (within
    # trim_at_bedding's 0.25 deg where the 10 deg of correction reach it, else the nearest:
    # 0.36 deg at one angle of this 100-pentagon smoke deposit; tests/loading/test_specimen.py
    # checks that choice), then restrained
    assert np.all(np.isfinite(ds["bedding_correction"])) and np.all(abs(ds["bedding_correction"]) <= 10)
    assert float(abs(ds["delta_trimmed"] - ds["delta"]).max()) <= 0.5
    for sp in (folder / "specimens").glob("*.nc"):
        assert Specimen.load(sp).attrs["rotation"] == "restrained"


@pytest.mark.heavy
def test_a_member_specimen_consolidated_to_a_target_void_ratio_is_cached_and_loads(tmp_path):
    from dembench.experiment import member_specimen
    from dembench.specimen import Specimen, initial_void_ratio

    short = dict(tolerance=0.05, kinetic_tolerance=1e-3, max_steps=30000)
    # e0 = 0.2296 at the first trial (friction 0.03), 0.2468 at 0.24, the fourth: 0.25 needs a
    # search (e0 is not monotonic in the friction at 60 pentagons: 0.26 was missed in 8 trials)
    protocol = Protocol("size_effect", (60,), 1, seed=4, target_void_ratio=0.25,
                        pluviation={"gravity": 5000.0, "max_steps": 60000},
                        consolidation=short)
    member = protocol.members()[0]
    path = member_specimen(protocol, member, tmp_path)
    sp = Specimen.load(path)                         # what the member's biaxial run reads
    assert sp.attrs["void_ratio_reached"] == 1
    assert abs(sp.attrs["initial_void_ratio"] - 0.25) <= protocol.void_ratio_tolerance
    assert initial_void_ratio(sp) == pytest.approx(sp.attrs["initial_void_ratio"], rel=1e-12)
    assert sp.attrs["protocol_sha256"] == protocol.digest()
    assert len(sp.attrs["trial_frictions"].split(",")) >= 2
    # out of reach (denser than friction 0 gives): the member still gets its specimen, the
    # densest, and a warning naming it, the key and why; the validation reports its e0
    dense = Protocol("size_effect", (60,), 1, seed=4, target_void_ratio=0.05,
                     pluviation={"gravity": 5000.0, "max_steps": 60000}, consolidation=short)
    with pytest.warns(UserWarning, match=r"size_60_rep_0\.nc: e0 \(outline\) = 0\.\d+ .* target_void_ratio "
                                         r"0\.05; the nearest, at friction 0 \(the densest"):
        path = member_specimen(dense, dense.members()[0], tmp_path / "dense")
    a = Specimen.load(path).attrs
    assert a["void_ratio_reached"] == 0 and a["consolidation_friction"] == 0.0
    assert a["trial_frictions"] == "0.03,0.0"
