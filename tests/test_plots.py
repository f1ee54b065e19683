"""The stages' figures: every axis labelled with its unit, a legend, sparse series visible,
3-D axes with equal scales and ticks that do not pile up."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from omegaconf import OmegaConf

from stages.lib.geometry.shapes import make_shape
from stages.grasp_quality.plots import plot_series, quality_over_time
from stages.lib.hands.reference import load
from stages.motion.plots import goal_path
from stages.reference_hand.plots import first_frame
from stages.synthesis.plots import keyframe_figure
from stages.lib.viz.axes3d import pyplot

UNIT = r"\(.+\)$"  # a label ends with its unit in parentheses


def _labelled(ax, z: bool = False) -> None:
    import re

    for label in (ax.get_xlabel(), ax.get_ylabel()) + ((ax.get_zlabel(),) if z else ()):
        assert re.search(UNIT, label), f"{label!r} has no unit"


def _cube(ax) -> None:
    spans = [np.ptp(lim) for lim in (ax.get_xlim(), ax.get_ylim(), ax.get_zlim())]
    assert spans == pytest.approx([spans[0]] * 3)  # equal scales: the path is not squashed
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        assert len(axis.get_major_locator()()) <= 6  # a few ticks, not a pile


def test_a_sparse_series_is_drawn_with_markers_through_its_samples():
    plt = pyplot()
    fig, ax = plt.subplots()
    t = np.linspace(0, 1, 9)
    y = np.full(9, np.nan)
    y[::4] = [1.0, 2.0, 3.0]
    line = plot_series(ax, t, y, "sparse")
    assert line.get_marker() not in (None, "None", "", " ")
    assert np.isfinite(line.get_ydata()).all() and len(line.get_ydata()) == 3
    dense = plot_series(ax, t, np.ones(9), "dense")
    assert dense.get_marker() in (None, "None", "", " ") and len(dense.get_xdata()) == 9
    plt.close(fig)


def test_the_grasp_quality_figure_shows_the_l_infinity_samples(tmp_path):
    F = 9
    t = np.linspace(0, 2, F)
    sparse = np.full(F, np.nan)
    sparse[::4] = 0.05
    q = {"epsilon_l1": np.full(F, 0.08), "epsilon_linf": sparse, "epsilon_exact": sparse * 1.2,
         "force_margin": np.ones(F)}
    tau = np.ones((F, 3))
    ax = quality_over_time(tmp_path / "q.png", t, q, tau, 0.5 * tau, np.full(3, 2.0), "test")
    linf = next(ln for ln in ax[0].get_lines() if "L-inf" in ln.get_label())
    assert linf.get_marker() not in (None, "None", "", " ") and len(linf.get_ydata()) == 3
    assert np.isfinite(linf.get_ydata()).all()
    for a in ax:
        assert a.get_ylabel() and a.get_legend() is not None
    assert ax[-1].get_xlabel() == "t (s)"
    assert (tmp_path / "q.png").stat().st_size > 0


def test_the_goal_path_figure_has_equal_scales_and_units(tmp_path):
    n = 20
    t = np.linspace(0, 2, n)
    pos = np.zeros((n, 3))
    pos[:, 0] = np.linspace(0, 0.05, n)  # a straight 50 mm path along x
    quat = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))
    path = SimpleNamespace(t=t, pos=pos, quat=quat, goal_mask=np.ones(n, bool),
                           ce_mask=np.zeros(n, bool), ce_target=pos)
    ax3d, ax, twin = goal_path(tmp_path / "g.png", path, "test")
    _labelled(ax3d, z=True)
    _cube(ax3d)
    assert ax3d.get_legend() is not None and ax.get_legend() is not None
    _labelled(ax)
    assert twin.get_ylabel() == "rotation from start (deg)"


@pytest.fixture(scope="module")
def dlr2():
    from pipeline.app import compose_config

    cfg = compose_config(["hand=dlr2"])
    return load(OmegaConf.to_container(cfg.hand, resolve=True))


def test_the_keyframe_figure_labels_its_axes_and_names_the_fingers(tmp_path, dlr2):
    K, N = 3, len(dlr2.fingers)
    P = SimpleNamespace(object_p=np.tile([0.0, 0.0, 0.12], (K, 1)),
                        object_R=np.tile(np.eye(3), (K, 1, 1)),
                        targets=np.tile([0.0, 0.0, 0.1], (K, N, 1)), c=np.ones((K, N)),
                        times=np.arange(K) * 0.5)
    axes = keyframe_figure(tmp_path / "k.png", dlr2, np.zeros((K, dlr2.nq)), P,
                           make_shape({"shape": "sphere", "radius": 0.05}), "test")
    assert len(axes) == K
    for ax in axes:
        _labelled(ax, z=True)
        _cube(ax)
    legend = axes[0].figure.legends[0]
    names = [t.get_text() for t in legend.get_texts()]
    assert [f.name for f in dlr2.fingers] == names[:N]


def test_the_reference_hand_figure_shows_the_hand_with_its_object(tmp_path, dlr2):
    contacts = np.array([[0.0, 0.05, 0.12], [0.0, -0.05, 0.12]])
    ax = first_frame(tmp_path / "r.png", dlr2, np.zeros(dlr2.nq),
                     make_shape({"shape": "sphere", "radius": 0.05}), np.array([0, 0, 0.12]),
                     np.eye(3), contacts, np.array([0, 1]), "test")
    _labelled(ax, z=True)
    _cube(ax)
    names = [t.get_text() for t in ax.get_legend().get_texts()]
    assert all(f.name in names for f in dlr2.fingers) and "object surface" in names
    assert len(ax.get_lines()) >= len(dlr2.fingers)  # one chain per finger
    assert (tmp_path / "r.png").stat().st_size > 0
