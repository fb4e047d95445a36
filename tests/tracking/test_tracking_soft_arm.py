"""The tracking controller on a truly soft arm at control-rate steps (issue 10's arm).

The inverse-dynamics law prescribes n_s, m_s at every point, so the rod's own stiffness no
longer makes shooting stiff: solver="auto" takes single shooting for it (as Algorithm 4) where,
for the passive arm, it would go over all nodes. Before that, auto took the box scheme for a
rod with node terms at dt = 1 ms, and the first step failed.
"""

from __future__ import annotations

import numpy as np
import pytest
from softarm.control import TrackingController, references
from softarm.simulator import Simulator
from softarm.validation import soft_arm


def _controlled(N, dt, alpha, solver="auto", law="inverse_dynamics"):
    rod = soft_arm(N, 300.0)  # E 11.5 kPa, L 0.2 m, r 1 cm: a rope under its own weight
    sim = Simulator(rod, dt=dt, alpha=alpha, gravity=(0, 0, -9.81), solver=solver, max_substeps=1)
    ctl = TrackingController(sim, references.bending(rod.s, rod.length), law=law)
    ctl.start()
    return sim, ctl


@pytest.mark.parametrize("alpha", [0.0, -0.5])
def test_auto_tracks_the_soft_arm_at_one_millisecond(alpha):
    sim, ctl = _controlled(60, 1e-3, alpha)
    res = ctl.run(duration=0.3)
    rep = sim.last_report
    assert rep["solver"] == "shooting" and rep["segments"] == 1
    # the discretized (3.18) from an exact start: the error stays at the solver's tolerance
    # (measured 5e-10 for BDF2; the reference's curvature is up to 20 1/m)
    assert np.abs(res.u - res.u_ref).max() < 1e-6


def test_a_failed_node_keeps_auto_on_the_passive_arms_choice():
    sim, ctl = _controlled(60, 1e-3, 0.0)
    ctl.set_failed_nodes([30])  # that node is the passive rod: its stiffness is back
    ctl.run(duration=5e-3)
    assert sim.last_report["solver"] == "collocation"
    assert sim.last_report["segments"] == 60  # over all nodes: the box scheme with the term


def test_box_scheme_takes_each_intervals_slope_of_the_law():
    # The trapezoidal rule in arc length evaluates a node for each interval beside it; with
    # one evaluation for both, the reference's jump of M^d at mid-length was integrated into the
    # wrong intervals and the difference Jacobian saw another slope than the residual: the
    # static solve failed. Now Newton converges as with a consistent Jacobian. (The tracking
    # error then grows slowly with this scheme: 1.2e-7 at 0.1 s, 1.1e-3 at 1 s, measured; auto
    # takes single shooting for this law.)
    sim, ctl = _controlled(60, 5e-3, -0.5, solver="collocation_trapezoidal")
    iterations = []
    for _ in range(20):  # Newton with a consistent Jacobian: 2-3 iterations a step (measured)
        res = ctl.run(duration=5e-3)
        iterations.append(sim.last_report["iterations"])
    assert sim.last_report["arc_length_scheme"] == "trapezoidal"
    assert max(iterations) <= 5
    assert np.abs(res.u - res.u_ref).max() < 1e-5  # against curvatures of 20 1/m
