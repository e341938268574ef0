#!/usr/bin/env python3
"""What the ANHIR lung-lesion-3 landmarks themselves allow, computed from the landmarks alone
(no images, no registration), with numpy as an implementation independent of microvol's:

- best affine: the least-squares affine of each pair's 80 landmark correspondences, and its mean
  landmark error: no affine registration can do better (in the least-squares sense).
- leave-one-out thin-plate spline: each landmark predicted by a thin-plate spline through the
  other 79 correspondences. A smooth deformation that knew every other landmark exactly misses
  the left-out one by this much: annotation scatter plus structure finer than any smooth field.

Same pairs and units as bench/registration_bench.cpp (5 % image px, 20 ordered pairs; rTRE in %
of the reference image's diagonal). Prints one JSON object.

usage: landmark_floor.py DATA_DIR
"""
import itertools
import json
import sys

import numpy as np

STAINS = ["He", "CD31-3", "proSPC-4", "Cc10-5", "Ki67-7"]
WIDTH, HEIGHT = 892, 661  # the 5 % images


def landmarks(data, stain):
    path = f"{data}/landmarks-scale-50pc/user-PS/29-041-Izd2-w35-{stain}-les3.csv"
    rows = [line.split(",") for line in open(path).read().splitlines()[1:] if line.strip()]
    return np.array([[float(r[1]) / 10.0, float(r[2]) / 10.0] for r in rows])


def kernel(r):
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(r > 0, r * r * np.log(r), 0.0)


def thin_plate(source, target):
    """Interpolating thin-plate spline source -> target; returns a function of one point."""
    n = len(source)
    k = kernel(np.linalg.norm(source[:, None] - source[None], axis=2))
    p = np.hstack([np.ones((n, 1)), source])
    a = np.zeros((n + 3, n + 3))
    a[:n, :n] = k
    a[:n, n:] = p
    a[n:, :n] = p.T
    b = np.zeros((n + 3, 2))
    b[:n] = target
    w = np.linalg.solve(a, b)
    return lambda q: kernel(np.linalg.norm(source - q, axis=1)) @ w[:n] + w[n] + q @ w[n + 1:]


def main():
    data = sys.argv[1]
    diagonal = np.hypot(WIDTH, HEIGHT)
    affine, spline = [], []
    for ref, mov in itertools.permutations(STAINS, 2):
        pr, pm = landmarks(data, ref), landmarks(data, mov)
        n = min(len(pr), len(pm))
        pr, pm = pr[:n], pm[:n]
        x = np.hstack([pm, np.ones((n, 1))])
        m, *_ = np.linalg.lstsq(x, pr, rcond=None)
        affine.append(np.linalg.norm(x @ m - pr, axis=1).mean())
        misses = []
        for i in range(n):
            keep = np.arange(n) != i
            f = thin_plate(pm[keep], pr[keep])
            misses.append(np.linalg.norm(f(pm[i]) - pr[i]))
        spline.append(np.mean(misses))
    print(json.dumps({
        "best_affine_tre_px": float(np.mean(affine)),
        "best_affine_rtre_pct": float(100 * np.mean(affine) / diagonal),
        "loo_tps_tre_px": float(np.mean(spline)),
        "loo_tps_rtre_pct": float(100 * np.mean(spline) / diagonal),
        "loo_tps_worst_rtre_pct": float(100 * np.max(spline) / diagonal),
    }))


if __name__ == "__main__":
    main()
