"""cdpr-review's planned-vs-executed tension plot on a synthetic bag with known tensions."""
from __future__ import annotations

from types import SimpleNamespace as NS

import numpy as np

from cdpr_bringup.review import tension_plot


def _stamp(t):
    sec = int(np.floor(t))
    return NS(sec=sec, nanosec=int(round((t - sec) * 1e9)))


class _Bag:
    def __init__(self, topics):
        self.topics = topics

    def get(self, topic):
        return self.topics.get(topic, [])


def _bag(with_efforts=True, offset=0.3, start=100.0):
    names = [f"cable_{k + 1}" for k in range(8)]
    tp = np.linspace(0.0, 4.0, 401)
    planned = 10.0 + np.arange(8)[None, :] + 2.0 * np.sin(tp)[:, None]
    points = [NS(time_from_start=NS(sec=int(t), nanosec=int(round((t - int(t)) * 1e9))),
                 positions=[1.0] * 8, effort=list(planned[i]) if with_efforts else []) for i, t in enumerate(tp)]
    traj = NS(msg=NS(joint_names=names, points=points))
    te = np.arange(0.0, 4.5, 0.01)
    js = []
    for t in te:                         # executed = planned + offset (held at the end), joint order reversed
        row = 10.0 + np.arange(8) + 2.0 * np.sin(min(t, 4.0)) + offset
        js.append(NS(msg=NS(header=NS(stamp=_stamp(start + t)), name=names[::-1], effort=list(row[::-1]))))
    status = NS(msg=NS(header=NS(stamp=_stamp(start + 1.0)), sim_time=1.0, state=1))
    return _Bag({"/cdpr/cable_trajectory": [traj], "/cdpr/joint_states": js, "/cdpr/controller_status": [status]})


def test_comparison_aligns_times_and_joints_and_finds_the_gap():
    bag = _bag()
    c = tension_plot.tension_comparison(bag)
    assert c.names[0] == "cable_1" and c.planned.shape == (401, 8)
    np.testing.assert_allclose(c.executed_t[:3], [0.0, 0.01, 0.02], atol=1e-6)
    np.testing.assert_allclose(c.executed[0], 10.3 + np.arange(8), atol=1e-9)
    assert abs(c.max_gap() - 0.3) < 1e-3
    assert tension_plot.has_planned_tensions(bag) and not tension_plot.has_planned_tensions(_bag(False))


def test_plot_is_written_with_bounds_and_gap(tmp_path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    summary = {"tensions": {"t_min_n": 1.0, "t_max_n": 86.0}}
    tension_plot.plot_planned_vs_executed(_bag(offset=0.8), summary, tmp_path, plt)
    data = (tmp_path / "planned_tensions.png").read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    assert abs(summary["tensions"]["planned_vs_executed_max_gap_n"] - 0.8) < 1e-3
    assert summary["tensions"]["planning_margin_n"] == 0.5
