#!/usr/bin/env python3
"""Linear stability of candidate multi-time-step coupling schemes (issue 15), on a 1-D bridged bar.

Model A (the coarse one, an SEM stand-in): linear lumped-mass elements of size 1 on [0, 40]. Model B (the fine one,
a DEM stand-in): a spring-mass chain of spacing 1/r on [20, 60]. The overlap [20, 24] blends the two by a linear
partition of unity (A's mass and stiffness weighted by alpha, B's by 1 - alpha), and every B particle of the overlap
is tied to A's interpolation (the band multipliers of docs/COUPLING.md): C_A u_A + C_B u_B = 0, C_B = -selection.
Free ends, no damping, so a stable scheme has every eigenvalue of its one-coarse-step amplification matrix on or
inside the unit circle. A steps at dt_A = courant * h_A / c, B at dt_B = dt_A / r.

Each scheme is written as one coarse step acting on its state vector; the matrix is built column by column from
unit states and its spectral radius printed (1 within round-off: stable; above 1: a mode grows by that factor
every coarse step). The free bar's rigid-body translation (both models, tied) and the points of weight 0 (no mass,
no stiffness: they drift) have the eigenvalue 1 in Jordan blocks, which the eigenvalue solver returns only to about
sqrt(machine epsilon). Eigenvalues within RIGID = 1e-5 of 1 are therefore left out of every scheme's radius (as are
the passive entries of some states, which a step copies unchanged). A growing mode this close to 1 would not be
seen.

The chosen scheme is `impulse_margin` ("impulse by element"): A's elements overlapping the band plus `margin`
more, B and the ties advance at the fine step as the single-rate scheme does, A's other elements kick at the coarse
levels. The script prints its radii with margins 0, 1 and 2, the largest over a sweep of Courant numbers, and a
long run from a pulse in A (energy error and tie drift), next to the single-rate run (r = 1).
Usage: /usr/bin/python3 scripts/multirate_stability.py  (about two minutes)
"""
import numpy as np

RHO, YOUNG = 1.0, 1.0


class Bar:
    def __init__(self, ratio, courant):
        self.r = ratio
        h_a, n_a = 1.0, 40
        x0, x1, end_b = 20.0, 24.0, 60.0
        self.x_a = np.linspace(0.0, n_a * h_a, n_a + 1)
        self.x_b = np.arange(x0, end_b + 1e-9, h_a / ratio)
        alpha = lambda x: np.clip((x1 - x) / (x1 - x0), 0.0, 1.0)  # noqa: E731
        n_b = len(self.x_b)
        self.m_a = np.zeros(n_a + 1)
        self.k_a = np.zeros((n_a + 1, n_a + 1))
        self.k_a_elements = []  # A's weighted element stiffnesses, element e on nodes e, e + 1
        for e in range(n_a):
            w = alpha(0.5 * (self.x_a[e] + self.x_a[e + 1]))
            self.m_a[e:e + 2] += w * RHO * h_a / 2
            self.k_a_elements.append(w * YOUNG / h_a * np.array([[1, -1], [-1, 1]]))
            self.k_a[e:e + 2, e:e + 2] += self.k_a_elements[-1]
        self.first_band_element = int(round(x0 / h_a))  # elements 20..23 overlap the band
        h_b = h_a / ratio
        self.m_b = np.full(n_b, RHO * h_b)
        self.m_b[[0, -1]] *= 0.5
        self.m_b *= 1.0 - alpha(self.x_b)
        self.k_b = np.zeros((n_b, n_b))
        for k in range(n_b - 1):
            w = 1.0 - alpha(0.5 * (self.x_b[k] + self.x_b[k + 1]))
            self.k_b[k:k + 2, k:k + 2] += w * YOUNG / h_b * np.array([[1, -1], [-1, 1]])
        band = self.band = np.where((self.x_b > x0 + 1e-12) & (self.x_b <= x1 + 1e-12))[0]
        self.c_a = np.zeros((len(band), n_a + 1))
        self.c_b = np.zeros((len(band), n_b))
        for i, k in enumerate(band):
            e = min(int(self.x_b[k] // h_a), n_a - 1)
            s = (self.x_b[k] - self.x_a[e]) / h_a
            self.c_a[i, e], self.c_a[i, e + 1], self.c_b[i, k] = 1 - s, s, -1.0
        inverse = lambda m: np.where(m > 0, 1.0 / np.where(m > 0, m, 1.0), 0.0)  # noqa: E731
        self.im_a, self.im_b = inverse(self.m_a), inverse(self.m_b)
        self.h_a = self.c_a @ (self.im_a[:, None] * self.c_a.T)
        self.h_b = self.c_b @ (self.im_b[:, None] * self.c_b.T)
        self.dt_a = courant * h_a / np.sqrt(YOUNG / RHO)
        self.dt_b = self.dt_a / ratio
        self.sizes = [n_a + 1, n_a + 1, n_b, n_b, len(band)]

    def free_a(self, u):
        return self.im_a * (-self.k_a @ u)

    def free_b(self, u):
        return self.im_b * (-self.k_b @ u)


def impulse(bar, s):
    """Impulse (r-RESPA) splitting: A's force kicks at the coarse levels, B's force and the ties at every fine
    level with A's tied points in free flight between; every kick projected on the ties. Symplectic."""
    r, ta, tb = bar.r, bar.dt_a, bar.dt_b
    ua, va, ub, vb, _ = np.split(s, np.cumsum(bar.sizes[:-1]))
    h_inv = np.linalg.inv(bar.h_a + bar.h_b)
    def level(ua, ub, weight_b):
        aa, ab = bar.free_a(ua), bar.free_b(ub)
        lam = h_inv @ (bar.c_a @ aa + weight_b * (bar.c_b @ ab))
        return aa - bar.im_a * (bar.c_a.T @ lam), ab - bar.im_b * (bar.c_b.T @ lam) / weight_b
    aa, ab = level(ua, ub, 1.0 / r)
    va, vb = va + ta / 2 * aa, vb + tb / 2 * ab
    for _ in range(1, r):
        ua, ub = ua + tb * va, ub + tb * vb
        ab_free = bar.free_b(ub)
        lam = h_inv @ (bar.c_b @ ab_free)
        va, vb = va - tb * bar.im_a * (bar.c_a.T @ lam), vb + tb * (ab_free - bar.im_b * (bar.c_b.T @ lam))
    ua, ub = ua + tb * va, ub + tb * vb
    aa, ab = level(ua, ub, 1.0 / r)
    va, vb = va + ta / 2 * aa, vb + tb / 2 * ab
    return np.concatenate([ua, va, ub, vb, s[-bar.sizes[-1]:]])


def split_stiffness(bar, margin):
    """A's stiffness split by element: the FINE part holds the elements that overlap the band (alpha > 0) and
    `margin` more toward A's side; the SLOW part the rest. With margin >= 1 no slow element touches a node in
    C_A's support."""
    k_slow, k_fine = np.zeros_like(bar.k_a), np.zeros_like(bar.k_a)
    for e, block in enumerate(bar.k_a_elements):
        (k_fine if e >= bar.first_band_element - margin else k_slow)[e:e + 2, e:e + 2] += block
    return k_slow, k_fine


class MarginOperators:
    """What one run of `impulse_margin` keeps: A's split stiffness and H^-1, factorised once."""
    def __init__(self, bar, margin):
        self.k_slow, self.k_fine = split_stiffness(bar, margin)
        self.h_inv = np.linalg.inv(bar.h_a + bar.h_b)


def impulse_margin(bar, s, margin, ops=None):
    """Impulse (r-RESPA) splitting by element: A's elements overlapping the band plus `margin` more, model B and
    the ties form the fine part, stepped r times by velocity Verlet exactly as the single-rate scheme steps the
    coupled system (free accelerations, Λ = H^-1 (C_A a_A + C_B a_B), corrected accelerations); A's other elements
    are the slow part, kicked by Δt_A/2 at each end of the coarse step, A's slow-only points drifting at constant
    velocity in between. With margin >= 1 the kicks touch no point in C_A's support, so the ties hold at every fine
    level without projecting the kicks, and the step is a composition of symplectic maps (RATTLE-type). With r = 1
    it is the single-rate scheme; with a margin reaching A's first element, the single-rate scheme at Δt_B.
    `s` may hold several states as columns."""
    ops = ops or MarginOperators(bar, margin)
    ua, va, ub, vb, rest = np.split(s, np.cumsum(bar.sizes[:-1]))
    return np.concatenate([*margin_step(bar, ops, ua, va, ub, vb), rest])


def margin_step(bar, ops, ua, va, ub, vb):
    r, ta, tb = bar.r, bar.dt_a, bar.dt_b
    im_a, im_b = (bar.im_a[:, None], bar.im_b[:, None]) if ua.ndim == 2 else (bar.im_a, bar.im_b)

    def fine(ua, ub):
        aa, ab = im_a * (-ops.k_fine @ ua), im_b * (-bar.k_b @ ub)
        lam = ops.h_inv @ (bar.c_a @ aa + bar.c_b @ ab)
        return aa - im_a * (bar.c_a.T @ lam), ab - im_b * (bar.c_b.T @ lam)

    va = va + ta / 2 * (im_a * (-ops.k_slow @ ua))
    aa, ab = fine(ua, ub)
    for _ in range(r):
        va, vb = va + tb / 2 * aa, vb + tb / 2 * ab
        ua, ub = ua + tb * va, ub + tb * vb
        aa, ab = fine(ua, ub)
        va, vb = va + tb / 2 * aa, vb + tb / 2 * ab
    va = va + ta / 2 * (im_a * (-ops.k_slow @ ua))
    return ua, va, ub, vb


def long_run(ratio, courant, steps, margin=1, chunk=2000):
    """`steps` coarse steps of `impulse_margin` from a Gaussian displacement pulse in A (width 3 h_A, centred at
    x = 10, at rest), B's tied particles on A's interpolation, B elsewhere at rest at 0. Returns the largest
    |E - E(0)| / E(0) at the coarse levels over the first tenth of the run and over all of it (E = ½ vᵀMv + ½ uᵀKu
    of both models, weighted as assembled), and the largest tie drift in u and in v relative to the largest |u|
    and |v| of the run. The states are kept `chunk` steps at a time and measured together."""
    bar = Bar(ratio, courant)
    ops = MarginOperators(bar, margin)
    n_a, n_b = bar.sizes[0], bar.sizes[2]
    ua = np.exp(-((bar.x_a - 10.0) / 3.0) ** 2) * (bar.m_a > 0)
    ub = np.zeros(n_b)
    ub[bar.band] = bar.c_a @ ua  # C_B = -selection: the ties hold at t = 0
    va, vb = np.zeros(n_a), np.zeros(n_b)
    e0 = 0.5 * (ua @ (bar.k_a @ ua) + ub @ (bar.k_b @ ub))
    de, de_tenth, du, dv, u_max, v_max = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    done = 0
    while done < steps:
        n = min(chunk, steps - done)
        saved = [np.empty((n, k)) for k in (n_a, n_a, n_b, n_b)]
        for i in range(n):
            ua, va, ub, vb = margin_step(bar, ops, ua, va, ub, vb)
            saved[0][i], saved[1][i], saved[2][i], saved[3][i] = ua, va, ub, vb
        u_a, v_a, u_b, v_b = saved
        e = 0.5 * (np.einsum("ij,ij->i", v_a * bar.m_a, v_a) + np.einsum("ij,ij->i", v_b * bar.m_b, v_b)
                   + np.einsum("ij,ij->i", u_a @ bar.k_a, u_a) + np.einsum("ij,ij->i", u_b @ bar.k_b, u_b))
        de = max(de, np.abs(e - e0).max())
        if done < steps // 10:
            de_tenth = max(de_tenth, np.abs(e[:steps // 10 - done] - e0).max())
        du = max(du, np.abs(u_a @ bar.c_a.T + u_b @ bar.c_b.T).max())
        dv = max(dv, np.abs(v_a @ bar.c_a.T + v_b @ bar.c_b.T).max())
        u_max = max(u_max, np.abs(u_a).max(), np.abs(u_b).max())
        v_max = max(v_max, np.abs(v_a).max(), np.abs(v_b).max())
        done += n
    return de_tenth / e0, de / e0, du / u_max, dv / v_max


def linear_interface(bar, s, energy_consistent):
    """B's tied points follow A's piecewise-linear displacement (constant half-step velocity inside the coarse
    step, B-local multipliers there). The coarse-level multipliers satisfy the ties; the split between A's and
    B's is either energy-consistent (the discrete interface work vanishes: Λ_A^n + Λ_A^{n+1} = trapezoid of Λ_B,
    a two-step recurrence) or momentum-consistent (A gets B's inside reactions one coarse step late)."""
    r, ta, tb = bar.r, bar.dt_a, bar.dt_b
    ua, va, ub, vb, d = np.split(s, np.cumsum(bar.sizes[:-1]))
    h_inv = np.linalg.inv(bar.h_a + bar.h_b)
    hb_inv = np.linalg.inv(bar.h_b)
    x = h_inv @ (bar.c_a @ bar.free_a(ua) + bar.c_b @ bar.free_b(ub) / r - bar.h_a @ d)
    lam_a, lam_b = d + x, r * x
    va = va + ta * (bar.free_a(ua) - bar.im_a * (bar.c_a.T @ lam_a))
    vb = vb + tb * (bar.free_b(ub) - bar.im_b * (bar.c_b.T @ lam_b))
    inside = np.zeros_like(d)
    for _ in range(1, r):
        ub = ub + tb * vb
        ab_free = bar.free_b(ub)
        lam = hb_inv @ (bar.c_b @ ab_free)
        inside += 2.0 / r * lam
        vb = vb + tb * (ab_free - bar.im_b * (bar.c_b.T @ lam))
    ub, ua = ub + tb * vb, ua + ta * va
    d = inside - d if energy_consistent else 0.5 * inside
    return np.concatenate([ua, va, ub, vb, d])


def quadratic_interface(bar, s, g_b_weight):
    """B's tied points follow A's own central-difference trajectory (constant acceleration a_A^n inside the
    coarse step, B-local multipliers there), so displacement and velocity agree at every level; the coarse-level
    multipliers of A from the ordinary solve with B's free acceleration weighted by `g_b_weight`, B's tied rows
    kicked locally to A's new trajectory."""
    r, ta, tb = bar.r, bar.dt_a, bar.dt_b
    ua, va, ub, vb, c_prev = np.split(s, np.cumsum(bar.sizes[:-1]))
    h_inv = np.linalg.inv(bar.h_a + bar.h_b)
    hb_inv = np.linalg.inv(bar.h_b)
    ab_free = bar.free_b(ub)
    lam = h_inv @ (bar.c_a @ bar.free_a(ua) + g_b_weight * (bar.c_b @ ab_free))
    aa = bar.free_a(ua) - bar.im_a * (bar.c_a.T @ lam)
    c_now = bar.c_a @ aa
    rows = (r + 1) / 2 * c_now - (r - 1) / 2 * c_prev
    lam_b = hb_inv @ (bar.c_b @ ab_free + rows)
    vb = vb + tb * (ab_free - bar.im_b * (bar.c_b.T @ lam_b))
    va = va + ta * aa  # the two half kicks of level n
    ua = ua + ta * va
    for _ in range(1, r):
        ub = ub + tb * vb
        ab_free = bar.free_b(ub)
        lam_j = hb_inv @ (bar.c_b @ ab_free + c_now)
        vb = vb + tb * (ab_free - bar.im_b * (bar.c_b.T @ lam_j))
    ub = ub + tb * vb
    return np.concatenate([ua, va, ub, vb, c_now])


def gravouil_combescure(bar, s):
    """Gravouil-Combescure: velocity continuity at every fine level with A's velocity interpolated linearly
    between its coarse levels, A's link (multiplier) solution driven by the fine multiplier of the coarse level,
    Λ^m. Every fine equation holds Λ^m through A's interpolated velocity, so the coarse step is implicit in Λ^m;
    here it is solved exactly by linearity (Λ^m = Λ^m(0) + J Λ^m, J from unit probes: affordable in 1-D only).
    Newmark (β = 0, γ = 1/2) in predictor-corrector form in both models; the state holds the accelerations."""
    n_a, n_b, n_c = bar.sizes[0], bar.sizes[2], bar.sizes[4]

    def with_link(state, x):
        r, ta, tb = bar.r, bar.dt_a, bar.dt_b
        ua, va, aa, ub, vb, ab = np.split(state, np.cumsum([n_a, n_a, n_a, n_b, n_b]))
        ua_p, va_p = ua + ta * va + ta * ta / 2 * aa, va + ta / 2 * aa
        aa_free = bar.free_a(ua_p)
        va_free = va_p + ta / 2 * aa_free
        va_link = ta / 2 * bar.im_a * (bar.c_a.T @ x)
        for j in range(1, r + 1):
            s_j = j / r
            ub_p, vb_p = ub + tb * vb + tb * tb / 2 * ab, vb + tb / 2 * ab
            ab_free = bar.free_b(ub_p)
            vb_free = vb_p + tb / 2 * ab_free
            if j < r:
                lam = np.linalg.solve(tb / 2 * bar.h_b, -(bar.c_b @ vb_free +
                                      bar.c_a @ ((1 - s_j) * va + s_j * (va_free + va_link))))
            else:
                lam = np.linalg.solve(tb / 2 * bar.h_b + ta / 2 * bar.h_a, -(bar.c_b @ vb_free + bar.c_a @ va_free))
            ab = ab_free + bar.im_b * (bar.c_b.T @ lam)
            vb, ub = vb_free + tb / 2 * bar.im_b * (bar.c_b.T @ lam), ub_p
        aa = aa_free + bar.im_a * (bar.c_a.T @ lam)
        va = va_free + ta / 2 * bar.im_a * (bar.c_a.T @ lam)
        return lam, np.concatenate([ua_p, va, aa, ub, vb, ab])

    state = s[:3 * n_a + 3 * n_b]
    if not hasattr(bar, "gc_solve"):
        probe = np.column_stack([with_link(0 * state, e)[0] for e in np.eye(n_c)])
        bar.gc_solve = np.linalg.inv(np.eye(n_c) - probe)
    x = bar.gc_solve @ with_link(state, np.zeros(n_c))[0]
    return np.concatenate([with_link(state, x)[1], s[3 * n_a + 3 * n_b:]])


def gc_state_sizes(bar):
    n_a, n_b, n_c = bar.sizes[0], bar.sizes[2], bar.sizes[4]
    return [n_a, n_a, n_a, n_b, n_b, n_b, n_c]


def gc_drift(ratio, courant, steps):
    """Exact Gravouil-Combescure on a pulse started in A (at rest, clear of the overlap) for `steps` coarse
    steps: the largest interface drift in displacement and velocity, relative to the largest |u| and |v|."""
    bar = Bar(ratio, courant)
    n_a, n_b, n_c = bar.sizes[0], bar.sizes[2], bar.sizes[4]
    ua = np.exp(-((bar.x_a - 6.0) / 3.0) ** 2) * (bar.m_a > 0)
    aa = bar.free_a(ua)
    state = np.concatenate([ua, 0 * ua, aa, np.zeros(3 * n_b), np.zeros(n_c)])
    drift_u = drift_v = u_max = v_max = 0.0
    for _ in range(steps):
        state = gravouil_combescure(bar, state)
        ua, va, _, ub, vb, _, _ = np.split(state, np.cumsum(gc_state_sizes(bar)[:-1]))
        drift_u = max(drift_u, np.abs(bar.c_a @ ua + bar.c_b @ ub).max())
        drift_v = max(drift_v, np.abs(bar.c_a @ va + bar.c_b @ vb).max())
        u_max, v_max = max(u_max, np.abs(ua).max(), np.abs(ub).max()), max(v_max, np.abs(va).max(), np.abs(vb).max())
    return drift_u / u_max, drift_v / v_max


def margin_scheme(margin):
    scheme = lambda b, s: impulse_margin(b, s, margin)  # noqa: E731
    scheme.columns = True  # takes all unit states at once, as the columns of one matrix
    return scheme


SCHEMES = {
    "impulse (r-RESPA)": impulse,
    "impulse, A's band elements at the fine step (margin 0)": margin_scheme(0),
    "impulse, A's band elements + 1 element at the fine step": margin_scheme(1),
    "impulse, A's band elements + 2 elements at the fine step": margin_scheme(2),
    "linear interface, energy-consistent": lambda b, s: linear_interface(b, s, True),
    "linear interface, momentum-consistent": lambda b, s: linear_interface(b, s, False),
    "quadratic interface, g_B weight 1": lambda b, s: quadratic_interface(b, s, 1.0),
    "quadratic interface, g_B weight 1/4": lambda b, s: quadratic_interface(b, s, 0.25),
    "Gravouil-Combescure (exact, implicit in the coarse link)": gravouil_combescure,
}
RIGID = 1e-5  # eigenvalues this close to 1 are left out of every radius (see the module docstring)


def spectral_radius(scheme, ratio, courant):
    bar = Bar(ratio, courant)
    n = sum(gc_state_sizes(bar)) if scheme is gravouil_combescure else sum(bar.sizes)
    if getattr(scheme, "columns", False):
        step = scheme(bar, np.eye(n))
    else:
        step = np.column_stack([scheme(bar, e) for e in np.eye(n)])
    eigenvalues = np.linalg.eigvals(step)
    return np.abs(eigenvalues[np.abs(eigenvalues - 1) > RIGID]).max()


def main():
    cases = [(1, 0.9), (2, 0.5), (2, 0.9), (4, 0.5), (4, 0.9), (8, 0.9)]
    print("| scheme | " + " | ".join(f"r={r}, C={c}" for r, c in cases) + " |")
    print("|---|" + "---|" * len(cases))
    for name, scheme in SCHEMES.items():
        radii = [spectral_radius(scheme, r, c) for r, c in cases]
        print(f"| {name} | " + " | ".join(f"{x:.6f}" for x in radii) + " |", flush=True)
    print()
    courants = np.round(np.arange(0.30, 0.951, 0.05), 2)
    ratios = (2, 3, 4, 5, 8)
    print(f"| largest radius - 1 over C = {courants[0]}, {courants[1]}, ..., {courants[-1]} | "
          + " | ".join(f"r={r}" for r in ratios) + " |")
    print("|---|" + "---|" * len(ratios))
    for margin in (0, 1):
        worst = [max(spectral_radius(margin_scheme(margin), r, c) for c in courants) - 1 for r in ratios]
        print(f"| impulse by element, margin {margin} | " + " | ".join(f"{x:.0e}" for x in worst) + " |", flush=True)
    print()
    steps = 100000
    print(f"| impulse by element, margin 1, {steps} coarse steps | max abs(E - E0) / E0, first tenth | same, "
          "whole run | drift in u / max abs u | drift in v / max abs v |")
    print("|---|---|---|---|---|")
    runs = [(r, c, 1, "") for r in (1, 2, 4) for c in (0.5, 0.9)]
    runs.append((4, 0.9, Bar(4, 0.9).first_band_element, ", all of A at the fine step (single rate at dt_B)"))
    for r, c, margin, note in runs:
        tenth, whole, du, dv = long_run(r, c, steps, margin)
        label = f"r={r}, C={c}" + (" (single rate)" if r == 1 else note)
        print(f"| {label} | {tenth:.2e} | {whole:.2e} | {du:.1e} | {dv:.1e} |", flush=True)
    print()
    print("| Gravouil-Combescure, 1500 coarse steps | drift in u / max abs u | drift in v / max abs v |")
    print("|---|---|---|")
    for r, c in ((1, 0.5), (2, 0.5), (4, 0.5), (4, 0.9)):
        du, dv = gc_drift(r, c, 1500)
        print(f"| r={r}, C={c} | {du:.1e} | {dv:.1e} |", flush=True)


if __name__ == "__main__":
    main()
