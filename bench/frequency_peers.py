#!/usr/bin/python3
"""SciPy/numpy peers of bench/ident.cpp's frequency-domain and subspace benchmarks (issue 17).

Each peer does the computation of the C++ benchmark of the same name on the same data:
  BM_EstimateFrf1M      scipy.signal.csd / welch, Hann, 50 % overlap, H1 = S_uy / S_uu
  BM_FitTfest500Lines   scipy.optimize.least_squares (LM) on the same 500-line residuals and
                        parameterization, started from the modes 2 % off (the C++ benchmark
                        includes its own LSCF start)
  BM_FitN4sid64k        numpy.linalg.qr(mode="r") of the block Hankel matrix n4sid factors
                        (64 k samples, 1 input, 5 outputs, horizon 30: 360 columns), the step that
                        dominates PO-MOESP's cost
Prints CPU time (time.process_time), median of 3. Run with Debian's python3 (python3-scipy):
  /usr/bin/python3 bench/frequency_peers.py
"""
import time

import numpy as np
import scipy.optimize
import scipy.signal


def median_cpu(f, repeats=3):
    times = []
    for _ in range(repeats):
        t0 = time.process_time()
        f()
        times.append(time.process_time() - t0)
    return sorted(times)[len(times) // 2]


def mode_log(n):
    # White input through the benchmark's lightly damped mode (r = 0.999 at 8 mHz of fs).
    rng = np.random.default_rng(5)
    u = rng.standard_normal(n)
    r, c = 0.999, 2 * 0.999 * np.cos(2 * np.pi * 8e-3)
    y = scipy.signal.lfilter([0.0, 1.0], [1.0, -c, r * r], u)
    return u, y


def welch_h1(u, y, nperseg):
    _, s_uy = scipy.signal.csd(u, y, fs=1000.0, window="hann", nperseg=nperseg, detrend="constant")
    _, s_uu = scipy.signal.welch(u, fs=1000.0, window="hann", nperseg=nperseg, detrend="constant")
    return s_uy / s_uu


def tfest_problem():
    f = np.linspace(0.5, 80.0, 500)
    s = 2j * np.pi * f
    w1, w2, z1, z2 = 2 * np.pi * 6.0, 2 * np.pi * 31.0, 0.02, 0.04
    h = 1.0 / (s**2 + 2 * z1 * w1 * s + w1**2) + 2.0 / (s**2 + 2 * z2 * w2 * s + w2**2)
    rng = np.random.default_rng(3)
    sigma = 0.02 * np.abs(h)
    h = h + sigma / np.sqrt(2) * (rng.standard_normal(500) + 1j * rng.standard_normal(500))
    return f, h, 1.0 / sigma


def tfest_fit(f, h, w):
    w_ref = 2 * np.pi * f[-1]
    x = 2 * np.pi * f / w_ref
    jx = 1j * x

    def residual(th):
        n = th[0] * jx**2 + th[1] * jx + th[2]
        d = np.ones_like(jx)
        for i in range(2):
            om, zeta = np.exp(th[3 + 2 * i]), th[4 + 2 * i]
            d = d * (om * om - x * x + 2j * zeta * om * x)
        e = w * (h - n / d)
        return np.concatenate([e.real, e.imag])

    th0 = np.array([0.0, 0.0, 0.0,
                    np.log(2 * np.pi * 6.0 * 1.02 / w_ref), 0.021,
                    np.log(2 * np.pi * 31.0 * 0.98 / w_ref), 0.038])
    # The numerator for that start by linear least squares, as fit_tfest does.
    d0 = np.ones_like(jx)
    for i in range(2):
        om, zeta = np.exp(th0[3 + 2 * i]), th0[4 + 2 * i]
        d0 = d0 * (om * om - x * x + 2j * zeta * om * x)
    a = (w[:, None] * np.stack([jx**2, jx, np.ones_like(jx)], axis=1)) / d0[:, None]
    a = np.concatenate([a.real, a.imag])
    b = np.concatenate([(w * h).real, (w * h).imag])
    th0[:3] = np.linalg.lstsq(a, b, rcond=None)[0]
    return scipy.optimize.least_squares(residual, th0, method="lm", xtol=1e-12, ftol=1e-12)


def hankel_r(n=64000, outputs=5, horizon=30):
    rng = np.random.default_rng(13)
    z = rng.standard_normal((n, 1 + outputs))
    rows = n - 2 * horizon + 1
    h = np.empty((rows, 2 * horizon * (1 + outputs)))
    for k in range(2 * horizon):
        h[:, k * (1 + outputs):(k + 1) * (1 + outputs)] = z[k:k + rows]
    return np.linalg.qr(h, mode="r")


def main():
    u, y = mode_log(1 << 20)
    for seg in (232960, 16384):
        t = median_cpu(lambda: welch_h1(u, y, seg))
        print(f"BM_EstimateFrf1M peer (scipy welch/csd, nperseg {seg}): {1e3 * t:.1f} ms")
    f, h, w = tfest_problem()
    fit = tfest_fit(f, h, w)
    t = median_cpu(lambda: tfest_fit(f, h, w))
    w_ref = 2 * np.pi * f[-1]
    print(f"BM_FitTfest500Lines peer (scipy least_squares LM, {fit.nfev} evaluations): "
          f"{1e3 * t:.1f} ms; modes {np.exp(fit.x[3]) * w_ref / (2 * np.pi):.5f}, "
          f"{np.exp(fit.x[5]) * w_ref / (2 * np.pi):.5f} Hz")
    t = median_cpu(hankel_r)
    print(f"BM_FitN4sid64k peer (numpy QR, R only, of the 63 941 x 360 Hankel matrix): "
          f"{1e3 * t:.1f} ms")


if __name__ == "__main__":
    main()
