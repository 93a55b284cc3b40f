#!/usr/bin/env python3
"""An independent reference of the offline closed loop (SPEC §1-§9) in Python + numba, for
comparing speed with fofpidctl: the fofpd-fopid structure on the `tracking` scenario with a
gain file's gains, RK4 plant, Oustaloup cascades, Mamdani fuzzy PD, feedback linearisation, ITSE.

    python3 scripts/reference/arm_numba.py GAINS.toml [RUNS]

Prints the ITSE of one run and the time per run after the JIT warm-up (one core, runs one
after another), as `numba: ITSE <x> runs <n> ms/run <t> runs/s <r>`. Needs numpy and numba
(Debian: apt-get install python3-numba). With --numpy it runs the same loop without numba's
JIT (plain Python over numpy scalars), to show what the JIT buys.
"""
import sys
import time
import tomllib

import numpy as np

try:
    from numba import njit
except ImportError:  # the --numpy baseline still works
    njit = None

TS = 1e-3
TICKS = 10_000
SUB = 10
M = np.array([0.1, 0.1, 0.1])
L = np.array([0.8, 0.4, 0.2])
G = 9.81
Q0 = np.array([0.1, -0.6, -0.9])
N_OUST = 5
SIGMA = (20.0 / 6.0) / (2.0 * np.sqrt(2.0 * np.log(2.0)))
CENTRES = np.array([-10.0, -20.0 / 3.0, -10.0 / 3.0, 0.0, 10.0 / 3.0, 20.0 / 3.0, 10.0])
Y = np.linspace(-10.0, 10.0, 101)
TABLE = np.exp(-((Y[None, :] - CENTRES[:, None]) ** 2) / (2.0 * SIGMA * SIGMA))  # 7 x 101


def oustaloup(alpha):
    """Gain and Tustin sections (b0, b1, a1) of s^alpha, N = 5 over [1e-3, 1e3] rad/s."""
    wb, wh = 1e-3, 1e3
    den = 2 * N_OUST + 1
    c = 2.0 / TS
    sec = np.zeros((den, 3))
    for i, k in enumerate(range(-N_OUST, N_OUST + 1)):
        z = wb * (wh / wb) ** ((k + N_OUST + (1.0 - alpha) / 2.0) / den)
        p = wb * (wh / wb) ** ((k + N_OUST + (1.0 + alpha) / 2.0) / den)
        sec[i] = ((c + z) / (c + p), (z - c) / (c + p), (p - c) / (c + p))
    return wh**alpha, sec


def fuzzy(a, b, table):
    a = min(max(a, -10.0), 10.0)
    b = min(max(b, -10.0), 10.0)
    ma = np.empty(7)
    mb = np.empty(7)
    w = np.zeros(7)
    for s in range(7):
        ma[s] = np.exp(-((a - CENTRES[s]) ** 2) / (2.0 * SIGMA * SIGMA))
        mb[s] = np.exp(-((b - CENTRES[s]) ** 2) / (2.0 * SIGMA * SIGMA))
    for i in range(7):
        for j in range(7):
            o = min(max(i + j - 3, 0), 6)
            w[o] = max(w[o], min(ma[i], mb[j]))
    num = 0.0
    den = 0.0
    for n in range(101):
        mu = 0.0
        for s in range(7):
            mu = max(mu, min(w[s], table[s, n]))
        num += Y[n] * mu
        den += mu
    return num / den if den != 0.0 else 0.0


def filt(gain, sec, state, x):
    v = gain * x
    for i in range(sec.shape[0]):
        y = sec[i, 0] * v + sec[i, 1] * state[i, 0] - sec[i, 2] * state[i, 1]
        state[i, 0] = v
        state[i, 1] = y
        v = y
    return v


def terms(q1, q2, q3, w1, w2, w3, m1, m2, m3):
    """D(q) (its six distinct entries) and P + R + G, as printed in the paper (SPEC §1)."""
    l1, l2, l3 = 0.8, 0.4, 0.2
    c1 = np.cos(q1)
    c2, s2 = np.cos(q2), np.sin(q2)
    c3, s3 = np.cos(q3), np.sin(q3)
    c12 = np.cos(q1 + q2)
    c123 = np.cos(q1 + q2 + q3)
    c23, s23 = np.cos(q2 + q3), np.sin(q2 + q3)
    d11 = (m1 + m2 + m3) * l1 * l1 + (m2 + m3) * l2 * l2 + m3 * l3 * l3 + 2 * m3 * l1 * l3 * c23 + 2 * (m2 + m3) * l1 * l2 * c2 + 2 * m3 * l2 * l3 * c3
    d12 = (m2 + m3) * l2 * l2 + m3 * l3 * l3 + m3 * l1 * l3 * c23 + (m2 + m3) * l1 * l2 * c2 + 2 * m3 * l2 * l3 * c3
    d13 = m3 * l3 * l3 + m3 * l1 * l3 * c23 + m3 * l2 * l3 * c3
    d22 = (m2 + m3) * l2 * l2 + m3 * l3 * l3 + 2 * m3 * l2 * l3 * c3
    d23 = m3 * l3 * l3 + m3 * l2 * l3 * c3
    d33 = m3 * l3 * l3
    a = l1 * (m3 * l3 * s23 + m2 * l2 * s2 + m3 * l2 * s2)
    b = m3 * l3 * (l1 * s23 + l2 * s3)
    e = m3 * l2 * l3 * s3
    g3 = m3 * G * l3 * c123
    g2 = (m2 + m3) * G * l2 * c12 + g3
    g1 = (m1 + m2 + m3) * G * l1 * c1 + g2
    h1 = -a * w2 * w2 - b * w3 * w3 - 2 * a * w1 * w2 - 2 * b * w2 * w3 - 2 * b * w1 * w3 + g1
    h2 = a * w1 * w1 - e * w3 * w3 - 2 * e * w1 * w3 - 2 * e * w2 * w3 + g2
    h3 = b * w1 * w1 + e * w2 * w2 + 2 * e * w1 * w2 + g3
    return d11, d12, d13, d22, d23, d33, h1, h2, h3


def accel(q1, q2, q3, w1, w2, w3, t1, t2, t3, m1, m2, m3):
    """ddq from D ddq = tau - h by the 3 x 3 LDL^T factorisation (no inverse)."""
    d11, d12, d13, d22, d23, d33, h1, h2, h3 = terms(q1, q2, q3, w1, w2, w3, m1, m2, m3)
    b1, b2, b3 = t1 - h1, t2 - h2, t3 - h3
    l21 = d12 / d11
    l31 = d13 / d11
    e2 = d22 - l21 * d12
    l32 = (d23 - l31 * d12) / e2
    e3 = d33 - l31 * d13 - l32 * l32 * e2
    y2 = b2 - l21 * b1
    y3 = b3 - l31 * b1 - l32 * y2
    x3 = y3 / e3
    x2 = y2 / e2 - l32 * x3
    x1 = b1 / d11 - l21 * x2 - l31 * x3
    return x1, x2, x3


def run(gains, table, sections, m):
    """One 10 s tracking run; gains[j] = Kp1 Kp2 Kd1 Kd2 Ki; sections[j, f] = (gain, sec)."""
    m1, m2, m3 = m[0], m[1], m[2]
    n1, n2, n3 = M[0], M[1], M[2]
    q1, q2, q3 = Q0[0], Q0[1], Q0[2]
    w1, w2, w3 = 0.0, 0.0, 0.0
    states = np.zeros((3, 3, 2 * N_OUST + 1, 2))
    trap = np.zeros((3, 2))  # integrator output and previous input, per joint
    e = np.empty(3)
    v = np.empty(3)
    itse = 0.0
    prev = 0.0
    om = 0.2 * np.pi
    hh = TS / SUB
    for k in range(TICKS + 1):
        t = k * TS
        e[0] = q1 - np.sin(om * t)
        e[1] = q2 - np.sin(om * t - np.pi / 4)
        e[2] = q3 - np.sin(om * t - np.pi / 2)
        cur = t * (e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
        if k > 0:
            itse += TS * (prev + cur) / 2.0
        prev = cur
        if k == TICKS:
            break
        for j in range(3):
            kp1, kp2, kd1, kd2, ki = gains[j, 0], gains[j, 1], gains[j, 2], gains[j, 3], gains[j, 4]
            de = filt(sections[j, 0, 0, 0], sections[j, 0, 1:], states[j, 0], e[j])
            y = fuzzy(kp1 * e[j], kd1 * de, table)
            fi = filt(sections[j, 2, 0, 0], sections[j, 2, 1:], states[j, 2], y)
            trap[j, 0] += TS * (fi + trap[j, 1]) / 2.0
            trap[j, 1] = fi
            dy = filt(sections[j, 1, 0, 0], sections[j, 1, 1:], states[j, 1], y)
            v[j] = kp2 * y + ki * trap[j, 0] + kd2 * dy
        d11, d12, d13, d22, d23, d33, h1, h2, h3 = terms(q1, q2, q3, w1, w2, w3, n1, n2, n3)
        t1 = min(max(d11 * v[0] + d12 * v[1] + d13 * v[2] + h1, -200.0), 200.0)
        t2 = min(max(d12 * v[0] + d22 * v[1] + d23 * v[2] + h2, -200.0), 200.0)
        t3 = min(max(d13 * v[0] + d23 * v[1] + d33 * v[2] + h3, -200.0), 200.0)
        for _ in range(SUB):
            a1, a2, a3 = accel(q1, q2, q3, w1, w2, w3, t1, t2, t3, m1, m2, m3)
            b1, b2, b3 = accel(q1 + 0.5 * hh * w1, q2 + 0.5 * hh * w2, q3 + 0.5 * hh * w3,
                               w1 + 0.5 * hh * a1, w2 + 0.5 * hh * a2, w3 + 0.5 * hh * a3, t1, t2, t3, m1, m2, m3)
            vb1, vb2, vb3 = w1 + 0.5 * hh * a1, w2 + 0.5 * hh * a2, w3 + 0.5 * hh * a3
            c1, c2, c3 = accel(q1 + 0.5 * hh * vb1, q2 + 0.5 * hh * vb2, q3 + 0.5 * hh * vb3,
                               w1 + 0.5 * hh * b1, w2 + 0.5 * hh * b2, w3 + 0.5 * hh * b3, t1, t2, t3, m1, m2, m3)
            vc1, vc2, vc3 = w1 + 0.5 * hh * b1, w2 + 0.5 * hh * b2, w3 + 0.5 * hh * b3
            d1, d2, d3 = accel(q1 + hh * vc1, q2 + hh * vc2, q3 + hh * vc3,
                               w1 + hh * c1, w2 + hh * c2, w3 + hh * c3, t1, t2, t3, m1, m2, m3)
            vd1, vd2, vd3 = w1 + hh * c1, w2 + hh * c2, w3 + hh * c3
            q1, q2, q3 = (q1 + hh / 6.0 * (w1 + 2 * vb1 + 2 * vc1 + vd1),
                          q2 + hh / 6.0 * (w2 + 2 * vb2 + 2 * vc2 + vd2),
                          q3 + hh / 6.0 * (w3 + 2 * vb3 + 2 * vc3 + vd3))
            w1, w2, w3 = (w1 + hh / 6.0 * (a1 + 2 * b1 + 2 * c1 + d1),
                          w2 + hh / 6.0 * (a2 + 2 * b2 + 2 * c2 + d2),
                          w3 + hh / 6.0 * (a3 + 2 * b3 + 2 * c3 + d3))
    return itse


def load(path):
    with open(path, "rb") as f:
        g = tomllib.load(f)
    assert g["controller"] == "fofpd-fopid", "the reference implements fofpd-fopid only"
    gains = np.zeros((3, 5))
    # sections[j, f]: row 0 holds the gain, rows 1.. the Tustin sections; f = D^mu1, D^mu2, s^(1-lambda)
    sections = np.zeros((3, 3, 2 * N_OUST + 2, 3))
    for j in range(3):
        p = g[f"L{j + 1}"]
        gains[j] = (p["Kp1"], p["Kp2"], p["Kd1"], p["Kd2"], p["Ki"])
        for f, alpha in enumerate((p["mu1"], p["mu2"], 1.0 - p["lambda"])):
            gain, sec = oustaloup(alpha)
            sections[j, f, 0, 0] = gain
            sections[j, f, 1:] = sec
    return gains, sections


def main():
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    plain = "--numpy" in sys.argv
    if not args:
        sys.exit(__doc__)
    runs = int(args[1]) if len(args) > 1 else 20
    gains, sections = load(args[0])
    global fuzzy, filt, terms, accel, run
    if not plain:
        if njit is None:
            sys.exit("numba is not installed (apt-get install python3-numba), or pass --numpy")
        fuzzy, filt, terms, accel = njit(fuzzy), njit(filt), njit(terms), njit(accel)
        run = njit(run)
    label = "numpy" if plain else "numba"
    t0 = time.perf_counter()
    itse = run(gains, TABLE, sections, M)  # JIT compile + one run
    warm = time.perf_counter() - t0
    t0 = time.perf_counter()
    for _ in range(runs):
        itse = run(gains, TABLE, sections, M)
    dt = (time.perf_counter() - t0) / runs
    print(f"{label}: ITSE {itse:.17e} runs {runs} ms/run {dt * 1e3:.2f} runs/s {1 / dt:.1f} (first call {warm:.2f} s)")


if __name__ == "__main__":
    main()
