"""The paper's Figs. 3 and 4, qualitatively, from the printed model (docs/theory.md, section 5)."""

import numpy as np


def pocket_of(m, point):
    from shapely.geometry import Point, Polygon

    for i, p in enumerate(m.pockets):
        if Polygon(p.polygon, [h for h in p.holes]).contains(Point(point)):
            return i
    return None


def test_case_i_has_one_small_pocket_at_the_origin(map_case_i, case_i):
    m = map_case_i
    assert m.unstable_roots_at_origin == 0
    assert len(m.pockets) == 1
    assert pocket_of(m, case_i.points["P2"]) == 0
    assert pocket_of(m, case_i.points["P1"]) == 0
    box_area = 0.3 * 1.5
    assert m.stable_area < 0.01 * box_area
    assert m.query(case_i.points["Q"]).verdict == "unstable"  # (0.2, 1.0), as the paper says


def test_case_ii_has_a_pocket_at_the_origin_and_one_near_tau2_of_one(map_case_ii, case_ii):
    m = map_case_ii
    assert len(m.pockets) == 2
    origin = pocket_of(m, (0.005, 0.005))
    assert origin is not None
    upper = [i for i, p in enumerate(m.pockets) if i != origin]
    ys = m.pockets[upper[0]].polygon[:, 1]
    assert ys.min() > 0.8 and ys.max() < 1.3 and ys.min() < 1.0 < ys.max()
    pts = case_ii.points
    assert m.query(pts["P1"]).verdict == "stable"
    assert m.query(pts["P3"]).verdict == "stable"
    assert m.query(pts["P4"]).verdict == "stable"
    assert m.query(pts["P6"]).verdict == "unstable"
    assert m.query(pts["P7"]).verdict == "stable"
    assert pocket_of(m, pts["P4"]) == pocket_of(m, pts["P7"]) == upper[0]


def test_case_ii_is_larger_than_case_i(map_case_i, map_case_ii):
    assert map_case_ii.stable_area > 20 * map_case_i.stable_area


def test_curve_points_are_roots_to_1e9_seconds(map_case_ii, case_ii):
    # Independent route: one Newton step on det(Delta(i omega, tau)) = 0 in (omega, tau2) at the
    # vertices; its size bounds the vertex's distance from the true curve (quadratic convergence).
    sysm = case_ii.system
    A0, (A1, A2) = sysm.A0, sysm.A
    rng = np.random.default_rng(7)
    verts = [(t, w) for c in map_case_ii.curves for t, w in zip(c.tau, c.omega)]
    for i in rng.choice(len(verts), size=200, replace=False):
        (t1, t2), w = verts[i]
        s = 1j * w
        e1, e2 = np.exp(-s * t1), np.exp(-s * t2)
        D = s * np.eye(4) - A0 - A1 * e1 - A2 * e2
        f = np.linalg.det(D)
        Di = np.linalg.inv(D)
        fw = f * np.trace(Di @ (1j * (np.eye(4) + t1 * A1 * e1 + t2 * A2 * e2)))
        ft = f * np.trace(Di @ (s * A2 * e2))
        step = np.linalg.solve([[fw.real, ft.real], [fw.imag, ft.imag]], [-f.real, -f.imag])
        assert abs(step[1]) < 1e-9


def test_crossing_curves_are_reported_and_are_double_roots(
    map_case_i, map_case_ii, case_i, case_ii
):
    # Degenerate case of docs/theory.md, section 3: where two curves cross, two roots sit on the
    # axis.
    from ctcr.spectral import generator_eigenvalues

    for m, prob in ((map_case_i, case_i), (map_case_ii, case_ii)):
        assert m.crossing_points and any("two curves cross" in r for r in m.remarks)
        for tau, wa, wb in m.crossing_points:
            lam = generator_eigenvalues(prob.system.A0, prob.system.A, tau, 48)
            for w in (wa, wb):
                # Independent route: a collocation eigenvalue near i w. The point is the
                # intersection of chords drawn at box / 400, so it is within ~1e-5 s of the true
                # one, where the roots lie within |ds/dtau| 1e-5 ~ 1e-4 of the axis.
                assert np.min(np.abs(lam - 1j * w)) < 2e-4 * max(1.0, w)
