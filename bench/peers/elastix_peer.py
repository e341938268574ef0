#!/usr/bin/env python3
"""Peer for bench/registration_bench.cpp: Debian's elastix on the same 20 ordered ANHIR
lung-lesion-3 pairs (every stain registered to every other). PARAMETER_FILE is the affine stage
(elastix-affine.txt); an optional ELASTIC_FILE (elastix-bspline.txt) is run after it in the same
elastix call. Reports per pair the wall time of the elastix process and the mean target
registration error of the landmarks in 5 % image pixels. Affine: measured like microvol's, moving
landmarks mapped into the reference (the affine inverted exactly). B-spline (not invertible in
closed form): transformix maps the reference landmarks into the moving image and the distance to
the moving landmarks is taken there (the sections' scales differ by < 5 %). Prints one JSON
object.

usage: elastix_peer.py DATA_DIR WORK_DIR PARAMETER_FILE [THREADS] [ELASTIC_FILE]
"""
import itertools
import json
import os
import re
import subprocess
import sys
import time

import cv2
import numpy as np

STAINS = ["He", "CD31-3", "proSPC-4", "Cc10-5", "Ki67-7"]


def landmarks(path):
    rows = [line.strip().split(",") for line in open(path).read().splitlines()[1:] if line.strip()]
    return np.array([[float(r[1]) / 10.0, float(r[2]) / 10.0] for r in rows])


def gray_png(src, dst):
    # elastix reads scalar images. It gets what microvol registers on: inverted luma, tissue bright
    # on dark glass (on plain luma the bright glass dominates elastix's centre-of-gravity
    # initialisation and the registration stays at the identity).
    cv2.imwrite(dst, 255 - cv2.cvtColor(cv2.imread(src), cv2.COLOR_BGR2GRAY))


def affine_from(transform_file):
    text = open(transform_file).read()
    p = [float(v) for v in re.search(r"\(TransformParameters ([^)]*)\)", text).group(1).split()]
    c = [float(v) for v in re.search(r"\(CenterOfRotationPoint ([^)]*)\)", text).group(1).split()]
    a = np.array([[p[0], p[1]], [p[2], p[3]]])
    t = np.array(p[4:6])
    c = np.array(c)
    return a, t, c  # maps fixed (reference) points to moving points: a (x - c) + c + t


def transformix_points(points, transform_file, out):
    """Reference (fixed) points mapped into the moving image by the transform elastix found."""
    listing = os.path.join(out, "fixed-points.txt")
    with open(listing, "w") as f:
        f.write("point\n%d\n" % len(points))
        for x, y in points:
            f.write(f"{x} {y}\n")
    subprocess.run(["transformix", "-def", listing, "-tp", transform_file, "-out", out],
                   check=True, stdout=subprocess.DEVNULL)
    mapped = []
    for line in open(os.path.join(out, "outputpoints.txt")):
        values = re.search(r"OutputPoint = \[ ([^\]]*)\]", line).group(1).split()
        mapped.append([float(v) for v in values])
    return np.array(mapped)


def main(argv):
    data, work, params = argv[0], argv[1], argv[2]
    threads = argv[3] if len(argv) > 3 else "2"
    elastic = argv[4] if len(argv) > 4 else None
    os.makedirs(work, exist_ok=True)
    pairs = []
    for ref_stain, mov_stain in itertools.permutations(STAINS, 2):
        ref = f"29-041-Izd2-w35-{ref_stain}-les3"
        mov = f"29-041-Izd2-w35-{mov_stain}-les3"
        fixed = os.path.join(work, ref + ".png")
        moving = os.path.join(work, mov + ".png")
        gray_png(os.path.join(data, "scale-5pc", ref + ".jpg"), fixed)
        gray_png(os.path.join(data, "scale-5pc", mov + ".jpg"), moving)
        out = os.path.join(work, f"{mov}-to-{ref}")
        os.makedirs(out, exist_ok=True)
        start = time.perf_counter()
        stages = ["-p", params] + (["-p", elastic] if elastic else [])
        subprocess.run(["elastix", "-f", fixed, "-m", moving] + stages + ["-out", out,
                        "-threads", threads], check=True, stdout=subprocess.DEVNULL)
        seconds = time.perf_counter() - start
        ref_points = landmarks(os.path.join(data, "landmarks-scale-50pc", "user-PS", ref + ".csv"))
        mov_points = landmarks(os.path.join(data, "landmarks-scale-50pc", "user-PS", mov + ".csv"))
        count = min(len(ref_points), len(mov_points))
        ref_points, mov_points = ref_points[:count], mov_points[:count]
        if elastic:
            mapped = transformix_points(ref_points, os.path.join(out, "TransformParameters.1.txt"),
                                        out)
            tre = float(np.mean(np.linalg.norm(mapped - mov_points, axis=1)))
        else:
            a, t, c = affine_from(os.path.join(out, "TransformParameters.0.txt"))
            # Invert fixed->moving to map moving landmarks into the reference:
            # x = a^-1 (y - c - t) + c
            mapped = (np.linalg.inv(a) @ (mov_points - c - t).T).T + c
            tre = float(np.mean(np.linalg.norm(mapped - ref_points, axis=1)))
        before = float(np.mean(np.linalg.norm(mov_points - ref_points, axis=1)))
        height, width = cv2.imread(fixed, cv2.IMREAD_GRAYSCALE).shape
        pairs.append({"pair": f"{mov_stain}->{ref_stain}", "seconds": seconds, "tre_px": tre,
                      "tre_pct": 100 * tre / float(np.hypot(width, height)),
                      "tre_before_px": before})
    print(json.dumps({"pairs": pairs,
                      "mean_tre_px": float(np.mean([p["tre_px"] for p in pairs])),
                      "mean_tre_pct": float(np.mean([p["tre_pct"] for p in pairs])),
                      "worst_tre_pct": float(np.max([p["tre_pct"] for p in pairs])),
                      "mean_seconds": float(np.mean([p["seconds"] for p in pairs]))}))


if __name__ == "__main__":
    main(sys.argv[1:])
