"""The body path's programme, step by step (bodypath: the layout of its unknowns, the contacts
at each sample, and the support-polygon, sector and body rows), on a real problem: the crawl's
for 20 cm forward."""

from __future__ import annotations

import math

import numpy as np
import pytest

from spidercal.gait import bodypath, crawl
from spidercal.gait.tuning import CRAWL
from spidercal.profile import load


@pytest.fixture(scope="module")
def prob():
    p = load()
    d = crawl.Designer(p, crawl.Motion(0.0, 20.0, 0.0))
    tm = crawl.initial_timings(d, crawl.choose_order(d))[0]
    total = math.ceil(tm.total * d.rate - 1e-9) / d.rate
    problem, _ = crawl._problem(d, tm, total, d.need + CRAWL.programme.lp_buffer, CRAWL.programme.lp_erosion)
    return problem


@pytest.fixture(scope="module")
def solved(prob):
    return bodypath.solve(prob)


def evaluate(rows, x):
    """(Σ v·x per row, b) of the rows collected."""
    r, c, v = (np.concatenate(a) for a in (rows.r, rows.c, rows.v))
    lhs = np.zeros(rows.n)
    np.add.at(lhs, r, v * x[c])
    return lhs, np.concatenate(rows.b)


def test_the_layout_puts_coefficients_then_footholds_then_slacks(prob):
    lay = bodypath._Layout(prob)
    assert np.all(lay.pinned[:3] == prob.start) and np.all(lay.pinned[-3:] == prob.end)
    assert np.all(lay.coef_index[:3] == -1) and np.all(lay.coef_index[-3:] == -1)
    fixed = [k for k, st in enumerate(prob.stances) if st.fixed]
    assert np.all(lay.st_var[fixed] == -1)
    assert list(lay.st_var[lay.free_st]) == [2 * lay.n_free + 2 * k for k in range(len(lay.free_st))]
    assert lay.n_var == 2 * lay.n_free + 2 * len(lay.free_st) + 3 * lay.n_sw + lay.n_ss
    assert lay.n_sw == len(prob.swings) and lay.n_ss == 4


def test_the_contacts_say_which_stance_each_leg_stands_on(prob):
    lay = bodypath._Layout(prob)
    at = bodypath._Contacts(prob, lay.spline)
    for k, st in enumerate(prob.stances):
        inside = (at.t > st.start + 1e-9) & (at.t < st.end - 1e-9)
        assert np.all(at.on[inside, st.leg] == k)
    for leg, lift, land in prob.swings:
        inside = (at.t > lift + 1e-9) & (at.t < land - 1e-9)
        assert inside.any() and np.all(at.on[inside, leg] == -1)
        s = at.air_s[inside, leg]
        assert np.all((0 <= s) & (s <= 1)) and np.all(np.diff(s) >= 0)  # from the last foothold to the next


def rows_at(prob, coef, points, which):
    lay = bodypath._Layout(prob)
    at = bodypath._Contacts(prob, lay.spline)
    b0, b2 = lay.spline.basis(at.t, 0), lay.spline.basis(at.t, 2)
    c_est = np.einsum("sk,skd->sd", b0[1], coef[b0[0][:, None] + np.arange(4)])
    rows = bodypath._Rows()
    if which == "support":
        bodypath._support_rows(rows, lay, at, b0, b2, points, coef, c_est, prob.height / 981.0, prob.margin, None)
    elif which == "sectors":  # the CoM in the body frame as the legs put it, as the programme's later rounds do
        com_rel = bodypath._model_com(prob, points, c_est, at.cy, at.sy, at.on, at.air_prev, at.air_next, at.air_s, at.com_rel)
        bodypath._sector_rows(rows, lay, at, prob, b0, points, c_est, com_rel, None)
    return evaluate(rows, lay.estimate(coef, points))


def test_the_support_rows_are_the_polygon_s_margins_at_their_estimate(prob, solved):
    """At the point they are written at, the linearised rows are exact: each row's excess is the
    margin its CoM (or ZMP) lacks to that edge of the planted feet, computed here directly."""
    points = np.array([st.point for st in solved.stances])
    away = solved.coef.copy()
    away[3:-3] += np.array([30.0, 0.0])  # the body 30 cm to the right mid-walk (the start and end stay pinned)
    for coef in (solved.coef, away):
        lhs, b = rows_at(prob, coef, points, "support")
        lay = bodypath._Layout(prob)
        at = bodypath._Contacts(prob, lay.spline)
        c = lay.spline.evaluate(coef, at.t, 0)
        zmp = c - prob.height / 981.0 * lay.spline.evaluate(coef, at.t, 2)
        worst = -np.inf
        for s_idx in range(at.count):
            down = np.nonzero(at.on[s_idx] >= 0)[0]
            if len(down) < 3:
                continue
            feet = points[at.on[s_idx, down]]
            centre = feet.mean(axis=0)
            ring = feet[np.argsort(np.arctan2(feet[:, 1] - centre[1], feet[:, 0] - centre[0]))]
            for p in (c[s_idx], zmp[s_idx]):
                for a, bb in zip(ring, np.roll(ring, -1, axis=0)):
                    e = bb - a
                    inside = (e[0] * (p - a)[1] - e[1] * (p - a)[0]) / np.hypot(*e)
                    worst = max(worst, prob.margin - inside)
        assert np.isclose(np.max(lhs - b), worst, atol=1e-9)
    assert worst > 5.0  # far off: caught


def test_the_sector_rows_catch_a_foot_outside_its_sector(prob, solved):
    points = np.array([st.point for st in solved.stances])
    lhs, b = rows_at(prob, solved.coef, points, "sectors")
    assert np.max(lhs - b) < 1.0  # the plan: within (to the last round's first order and CoM estimate)
    away = solved.coef.copy()
    away[3:-3] += np.array([30.0, 0.0])
    lhs, b = rows_at(prob, away, points, "sectors")
    assert np.max(lhs - b) > 5.0  # the body 30 cm away: its feet far out of reach


def test_the_body_rows_bound_its_acceleration(prob, solved):
    lay = bodypath._Layout(prob)
    spline = lay.spline
    knots = np.arange(spline.n + 1) * spline.h
    jerk = (np.arange(spline.n), np.broadcast_to(np.array([-1.0, 3.0, -3.0, 1.0]) / spline.h**3, (spline.n, 4)))
    kink = np.where(np.arange(lay.count)[:, None] == lay.count // 2, 5.0, 0.0)
    for coef, holds in ((solved.coef, True), (solved.coef + kink, False)):
        rows = bodypath._Rows()
        bodypath._body_rows(rows, lay, prob, spline.basis(knots, 2), jerk)
        lhs, b = evaluate(rows, lay.estimate(coef, np.array([st.point for st in prob.stances])))
        assert np.all(lhs <= b + 1e-9) == holds  # the plan: within; a kink of 5 cm in it: too violent


def test_the_crawl_s_knobs_live_in_one_tuning_object():
    """No tuning constant is left at the top of crawl.py, bodypath.py or drive.py: they are CRAWL's and DRIVE's."""
    import re
    from dataclasses import fields

    from spidercal.gait import tuning

    from spidercal.gait import drive

    knobs = {f.name for section in fields(tuning.CrawlTuning) for f in fields(getattr(tuning.CRAWL, section.name))}
    knobs |= {f.name for f in fields(tuning.DRIVE)}
    assert {"min_duty", "lp_buffer", "load_spare", "trust", "knot", "bolder_gain", "window", "stop_hold"} <= knobs
    for module in (crawl, bodypath, drive):
        text = open(module.__file__, encoding="utf-8").read()
        constants = set(re.findall(r"^([A-Z][A-Z_0-9]*) = ", text, flags=re.M))
        assert not {c.lower() for c in constants} & knobs, constants
