"""benchmarks/membrane_share.py against the share of a bulged hexagon, worked by hand."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

_path = Path(__file__).resolve().parents[2] / "benchmarks" / "membrane_share.py"
_spec = importlib.util.spec_from_file_location("membrane_share", _path)
membrane_share = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(membrane_share)


def _bulged(w, h, b, zigzag=0.0, n=41, power=1):
    """Counter-clockwise outline: platens of width w at y = 0 and h, sides bulged by b at
    mid-height, straight to it (power 1: a hexagon) or as a parabola (power 2)."""
    y = np.linspace(0.0, h, n)
    x = 0.5 * w + b * (1.0 - np.abs(2.0 * y / h - 1.0) ** power)
    x[1:-1] += zigzag * (-1.0) ** np.arange(1, n - 1)
    right = np.column_stack([x, y])
    left = np.column_stack([-x, y])[::-1]
    return np.vstack([[[-0.5 * w, 0.0]], right, left[:-1]])


def test_a_rectangle_adds_nothing_and_a_bulge_adds_p_b_over_mean_width():
    p, w, h = 1e5, 1.0, 2.2
    assert membrane_share.membrane_share(_bulged(w, h, 0.0), p) == pytest.approx(0.0, abs=1e-9)
    # pressure p on sides bulged by b at mid-height: the vertical loads of the sloping halves
    # give sum f_y (y - yc) = -p b h, over the area (w + b) h
    for b in (0.05, 0.2):
        assert membrane_share.membrane_share(_bulged(w, h, b), p) == pytest.approx(p * b / (w + b),
                                                                                   rel=1e-12)


def test_smoothing_removes_a_zigzag_and_keeps_the_bulge_and_the_platens():
    p, w, h, b = 1e5, 1.0, 2.2, 0.1
    rough = _bulged(w, h, b, zigzag=0.01, n=81, power=2)
    smooth = membrane_share.smoothed(rough, window=6.5 * h / 80)      # 7 points
    # the platens' corners stay where they were
    np.testing.assert_array_equal(smooth[np.isin(np.abs(rough[:, 1]), (0.0, h))][:, 1],
                                  rough[np.isin(np.abs(rough[:, 1]), (0.0, h))][:, 1])
    inner = (rough[:, 1] > 0.1 * h) & (rough[:, 1] < 0.9 * h)
    target = _bulged(w, h, b, n=81, power=2)
    assert np.max(np.abs(smooth[inner, 0] - target[inner, 0])) < 0.2 * np.max(
        np.abs(rough[inner, 0] - target[inner, 0]))
    assert membrane_share.membrane_share(smooth, p) == pytest.approx(
        membrane_share.membrane_share(target, p), rel=0.02)


def test_the_barrel_of_a_bulged_hexagon_is_its_bulge_over_the_platen_width():
    # area (w + b) h over height h is the mean width w + b; the platens are w wide
    w, h = 1.0, 2.2
    for b in (0.0, 0.05, 0.2):
        assert membrane_share.barrel(_bulged(w, h, b)) == pytest.approx(b / w, rel=1e-12, abs=1e-12)


def test_the_share_is_the_pressure_times_one_less_the_platen_over_the_mean_width():
    # an outline closed by two horizontal platens of unequal widths, its sides irregular:
    # p (1 - mean platen width / mean width) exactly (the pressure's virial is p times the area)
    rng = np.random.default_rng(3)
    h, p = 2.0, 1e5
    y = np.linspace(0.0, h, 30)
    right = np.column_stack([0.5 + 0.2 * rng.random(30), y])
    left = np.column_stack([-0.4 - 0.2 * rng.random(30), y])[::-1]
    right[0, 0], right[-1, 0], left[0, 0], left[-1, 0] = 0.5, 0.45, -0.4, -0.35
    outline = np.vstack([right, left])             # counter-clockwise, platens at y = 0 and h
    widths = (0.5 + 0.4, 0.45 + 0.35)             # bottom, top
    assert membrane_share.barrel(outline) > 0.0
    share = membrane_share.membrane_share(outline, p)
    assert share == pytest.approx(p * (1.0 - 1.0 / (1.0 + membrane_share.barrel(outline))), rel=1e-12)
    x, yy = outline[:, 0], outline[:, 1]
    area = 0.5 * abs(np.sum(x * np.roll(yy, -1) - np.roll(x, -1) * yy))
    assert share == pytest.approx(p * (1.0 - np.mean(widths) * h / area), rel=1e-12)
