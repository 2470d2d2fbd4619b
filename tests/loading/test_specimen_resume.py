"""A preparation stage killed between checkpoints resumes to the unbroken result, bit for bit."""

from pathlib import Path

import numpy as np
import pytest

from dembench.engine import Simulation
from dembench.specimen import (Specimen, consolidate, consolidate_to_void_ratio, fall_steps,
                               pluviate, trim)

DATA = Path(__file__).resolve().parents[1] / "data"
# the rains here are cut short on purpose; the warning has its own test
pytestmark = pytest.mark.filterwarnings("ignore:pluviate. not settled:UserWarning")


class Killed(Exception):
    pass


def kill_at_run(monkeypatch, n):
    """Make the n-th call of Simulation.run raise Killed; returns the call counter."""
    calls = [0]
    run = Simulation.run

    def run_or_die(self, *args, **kwargs):
        calls[0] += 1
        if calls[0] == n:
            raise Killed
        return run(self, *args, **kwargs)

    monkeypatch.setattr(Simulation, "run", run_or_die)
    return calls


def assert_same(a, b):
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.angles, b.angles)
    np.testing.assert_array_equal(a.box, b.box)
    assert a.attrs == b.attrs


@pytest.fixture(scope="module")
def deposit():
    """Four chunks of a rain of 40 pentagons: the bottom rows have landed."""
    return pluviate(40, seed=3, max_steps=8000)


@pytest.fixture(scope="module")
def cut():
    """60 pentagons trimmed out of the shipped specimen: a few thousand steps compact them."""
    return trim(Specimen.load(DATA / "specimen_200.nc"), 60)


def test_a_killed_pluviation_resumes_bitwise_and_refuses_another_ones_folder(deposit, tmp_path,
                                                                               monkeypatch):
    folder = tmp_path / "deposit"
    kill_at_run(monkeypatch, 3)
    with pytest.raises(Killed):
        pluviate(40, seed=3, max_steps=8000, checkpoint_dir=folder, checkpoint_every=0.0)
    monkeypatch.undo()
    calls = kill_at_run(monkeypatch, 0)
    resumed = pluviate(40, seed=3, max_steps=8000, checkpoint_dir=folder, checkpoint_every=0.0)
    assert calls[0] == 2            # 4 chunks of 2000 steps, 2 of them done before the kill
    assert_same(resumed, deposit)
    again = pluviate(40, seed=3, max_steps=8000, checkpoint_dir=folder)
    assert calls[0] == 2            # a finished stage is read back, not run again
    assert_same(again, deposit)
    with pytest.raises(ValueError, match="holds the progress of another stage.*delete the folder"):
        pluviate(40, seed=4, max_steps=8000, checkpoint_dir=folder)


def test_a_rain_stopped_unsettled_warns_and_goes_on_to_a_raised_max_steps(deposit, tmp_path):
    with pytest.warns(UserWarning, match="not settled after max_steps = 4000 .* raise max_steps"):
        early = pluviate(40, seed=3, max_steps=4000, checkpoint_dir=tmp_path)
    assert early.attrs["deposit_settled"] == 0 and early.attrs["deposition_steps"] == 4000
    with pytest.warns(UserWarning, match="max_steps = 8000"):
        on = pluviate(40, seed=3, max_steps=8000, checkpoint_dir=tmp_path)
    assert_same(on, deposit)


def test_the_default_step_cap_is_three_free_falls_of_the_lattice_top():
    # free fall of the top row onto the bed: sqrt(2 h / g) over the step; h grows as sqrt(N)
    small, large = fall_steps(625, height_to_width=1.0), fall_steps(20720)
    assert 150_000 < small < 230_000 and 450_000 < large < 650_000
    assert fall_steps(20720, gravity=2000.0) == pytest.approx(large / 2, rel=0.01)
    with pytest.raises(TypeError, match=r"unknown arguments \['max_steps'\]"):
        fall_steps(100, max_steps=10)
    with pytest.raises(ValueError, match="max_steps = 0"):
        pluviate(40, max_steps=0)


def test_a_restrained_consolidation_killed_in_its_release_resumes_bitwise(cut, tmp_path,
                                                                          monkeypatch):
    kw = dict(sigma0=1e5, friction=0.03, tolerance=0.05, kinetic_tolerance=1e-3,
              max_steps=3000, rotation="restrained")
    unbroken = consolidate(cut, **kw)
    assert unbroken.attrs["turn_median"] > 0.1 and unbroken.attrs["stress_left"] > 1e4
    kill_at_run(monkeypatch, 5)     # stage one: 3 chunks of 1000 steps; killed in stage two
    with pytest.raises(Killed):
        consolidate(cut, checkpoint_dir=tmp_path, checkpoint_every=0.0, **kw)
    monkeypatch.undo()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["released", "restrained"]
    assert_same(consolidate(cut, checkpoint_dir=tmp_path, **kw), unbroken)


def test_a_void_ratio_search_killed_in_a_trial_resumes_bitwise(cut, tmp_path, monkeypatch):
    kw = dict(sigma0=1e5, friction=0.03, tolerance=0.05, kinetic_tolerance=1e-3,
              max_steps=3000, max_trials=3, out_of_reach="nearest")
    unbroken = consolidate_to_void_ratio(cut, 0.05, **kw)
    # friction 0.03, then 0: the nearest is the first, the second is in the attributes
    assert unbroken.attrs["trial_frictions"] == "0.03,0.0"
    kill_at_run(monkeypatch, 6)     # trial_0 done (3 chunks), killed in trial_1
    with pytest.raises(Killed):
        consolidate_to_void_ratio(cut, 0.05, **kw, checkpoint_dir=tmp_path,
                                  checkpoint_every=0.0)
    monkeypatch.undo()
    resumed = consolidate_to_void_ratio(cut, 0.05, **kw, checkpoint_dir=tmp_path)
    assert_same(resumed, unbroken)
