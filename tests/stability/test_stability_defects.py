"""Regression tests of the engine defects the stability cases found (D1-D6, all fixed).

A defect found later gets a minimal reproducer here marked
``xfail(strict=True)``: a fix turns it into an unexpected pass, which fails the
suite until the marker (and the matching KNOWN entry in test_stability_cases.py)
is removed. docs/stability.md describes each defect, its numbers and its fix.
"""
import os
import shutil
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from dembench.engine import (ContactFriction, ContactLaw, Gravity, LineWall, Particles, Scene,
                             Simulation, WallServo)
from dembench.geometry import ShapeTable, pentagon
from dembench.validation.scenes import two_pentagons
from dembench.validation.standard import KN


def _frictional_impact(safety_factor):
    effects = [ContactFriction(0.5)]
    p = two_pentagons(0.05, 0.5, 20.0)
    sim = Simulation(Scene(p, ContactLaw(KN), [], effects), safety_factor=safety_factor)
    k0 = sim.energy()["kinetic"]
    sim.run(int(400 / safety_factor))
    assert sim.contacts()["contact_i"].size == 0      # the impact is over
    e = sim.energy()
    return e["balance_error"] / k0, e["friction_loss"] / k0


# D1 (fixed): the sliding loss used to be booked as limit * |slip|, first order in
# dt (2e-3 of the kinetic energy at the default step); the kicks now book the
# tangential force's work exactly, like the viscous forces'.
def test_frictional_impact_balances_and_its_friction_loss_converges():
    (e1, loss1), (e2, loss2) = _frictional_impact(0.2), _frictional_impact(0.1)
    assert abs(e1) <= 3e-5 and abs(e2) <= 3e-5       # measured 9.3e-6 and 5.4e-6, margin 3x
    assert loss1 > 0.04                               # 4.5 % of the kinetic energy is lost
    assert loss1 == pytest.approx(loss2, rel=1e-2)    # 0.5 % apart


# D2 (fixed): critical_time_step bounded a single contact, and at 0.9 x that step
# a frictional packing's tangential springs chattered; it now bounds the contact
# network too (tests/engine/test_critical_step.py has the reproducer).


# D3 (fixed): from_checkpoint used to validate the stored dt before applying dt=...
def test_checkpoint_written_above_critical_resumes_with_a_corrected_step(tmp_path):
    shapes = ShapeTable.from_polygons([pentagon(0.01)])
    p = Particles(shapes, [0], [[0.0, 0.01]], velocities=[[0.0, -0.1]])
    sim = Simulation(Scene(p, ContactLaw(1e7), [LineWall((0, 0), (0, 1))], [Gravity()]))
    crit = sim.critical_dt
    sim.set_time_step(3.0 * crit, validate=False)
    sim.run(2, checkpoint=tmp_path / "c.npz")
    back = Simulation.from_checkpoint(tmp_path / "c.npz", dt=0.2 * crit)
    assert back.dt == 0.2 * crit and back.step == 2


def _servo_scene():
    shapes = ShapeTable.from_polygons([pentagon(0.01)])
    pos = [[x, 0.0045 + 0.0095 * k] for k in range(3) for x in (-0.0095, 0.0, 0.0095)]
    p = Particles(shapes, [0] * len(pos), pos)
    walls = [LineWall((0.0, 0.0), (0.0, 1.0), name="bottom"),
             LineWall((0.0, 0.03), (0.0, -1.0), name="top"),
             LineWall((-0.016, 0.0), (1.0, 0.0), name="left"),
             LineWall((0.016, 0.0), (-1.0, 0.0), name="right")]
    return Simulation(Scene(p, ContactLaw(1e7), walls,
                            [Gravity(), ContactFriction(0.3),
                             WallServo("top", 20.0, 1e-3, 0.02)]))


# D4 (fixed): save_checkpoint used to store servo targets as constructed
def test_checkpoint_keeps_servo_targets(tmp_path):
    a = _servo_scene()
    a.run(3000)
    assert a.wall_force("top")[1] > 0.0             # the servo wall is pressing
    a.set_servo_target("top", 60.0)
    a.run(100)
    a.save_checkpoint(tmp_path / "c.npz")
    b = Simulation.from_checkpoint(tmp_path / "c.npz")
    a.run(500)
    b.run(500)
    assert np.array_equal(a.state.positions, b.state.positions)
    assert a.energy() == b.energy()           # the moving walls' shares of the losses too
    assert b.energy()["friction_loss"] > 0.0


# D6 (fixed): the guard saw overlaps and NaN only, and a frictional packing at
# 1.6 x critical chattered on; the time step is now checked against the contact
# network every Simulation.TIME_STEP_CHECK_EVERY steps
# (tests/engine/test_critical_step.py).


SCRIPT = textwrap.dedent("""
    import numpy as np
    from dembench.engine import kernels as K
    from dembench.engine.overlap import edge_planes

    def square(cx):
        v = np.zeros((12, 2))
        v[:4] = np.array([[0., 0.], [1., 0.], [1., 1.], [0., 1.]]) + [cx, 0.0]
        n, o = np.zeros((12, 2)), np.zeros(12)
        edge_planes(v, 4, n, o)
        return v, n, o

    (va, na, oa), (vb, nb, ob) = square(0.0), square(0.9)
    wv, wn, wo = np.stack([va, vb]), np.stack([na, nb]), np.stack([oa, ob])
    pos = np.array([[0.5, 0.5], [1.4, 0.5]])
    p2 = lambda: np.zeros((1, 2))
    p1 = lambda: np.zeros(1)
    out = [p2(), p2(), p2(), p2(), p1(), p1(), p1(), p2(), p2(), np.zeros(1, dtype=np.int8)]
    K.pair_forces.serial(np.array([[0, 1]]), pos, np.zeros((2, 2)), np.zeros(2), np.ones(2),
                         np.full(2, 0.75), np.ones(1), np.array([4]),
                         np.zeros(2, dtype=np.int64), wv, wn, wo, np.ones(1), np.zeros(1),
                         1e-3, None, None, 0.9, *out)
    print(repr(float(out[4][0])))
""")


# D5 (fixed): numba's cache=True keys a kernel on its own source file only, and
# kernels.py inlines overlap.py; dembench._numba now stamps every cached kernel
# with a digest of all the package's sources.
def test_editing_overlap_py_invalidates_the_compiled_kernels(tmp_path):
    import dembench
    src = os.path.dirname(os.path.dirname(dembench.__file__))
    work = tmp_path / "copy"
    shutil.copytree(os.path.join(src, "dembench"), work / "dembench",
                    ignore=shutil.ignore_patterns("__pycache__"))
    env = dict(os.environ, PYTHONPATH=str(work), NUMBA_CACHE_DIR=str(tmp_path / "cache"))

    def overlap_area():
        out = subprocess.run([sys.executable, "-c", SCRIPT], env=env, cwd=work,
                             capture_output=True, text=True, check=True)
        return float(out.stdout.strip().splitlines()[-1])

    before = overlap_area()                 # 0.1: two unit squares overlapping by 0.1
    path = work / "dembench" / "engine" / "overlap.py"
    text = path.read_text()
    assert "    area = 0.5 * area2\n" in text
    path.write_text(text.replace("    area = 0.5 * area2\n", "    area = 1.0 * area2\n"))
    after = overlap_area()
    assert before == pytest.approx(0.1)
    assert after == pytest.approx(0.2)      # a stale cache would give 0.1 again
