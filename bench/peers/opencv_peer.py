#!/usr/bin/env python3
"""Peer for bench/stages_bench.cpp: the same 2D operations written as a Python user would with
Debian's python3-opencv and numpy, on the same synthetic sections (PNG files from microvol-synth).
OpenCV runs on one thread, like the single-slice C++ benchmarks. Prints one JSON object:
{"<op>/<shape>": median seconds per call, ...}.

usage: opencv_peer.py SHAPE=PATH THRESHOLD [SHAPE=PATH THRESHOLD ...] [--repeat N]
"""
import json
import sys
import time

import cv2
import numpy as np


def disk(diameter):
    # Same digital disk as microvol's diskElement: centres within floor(D/2) of the grid centre.
    c = (diameter - 1) / 2.0
    r = diameter // 2
    y, x = np.mgrid[0:diameter, 0:diameter]
    return (((x - c) ** 2 + (y - c) ** 2) <= r * r).astype(np.uint8)


def gray_of(image):
    return image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)


def max_of(image):
    return 65535 if image.dtype == np.uint16 else 255


def stretch(image, low=1.0, high=99.0):
    gray = gray_of(image)
    levels = max_of(image) + 1
    cdf = np.cumsum(np.bincount(gray.ravel(), minlength=levels))
    lo = int(np.searchsorted(cdf, low / 100.0 * gray.size))
    hi = int(np.searchsorted(cdf, high / 100.0 * gray.size))
    if hi <= lo:
        return image.copy()
    lut = np.clip(np.round((np.arange(levels) - lo) * (max_of(image) / (hi - lo))), 0, max_of(image))
    return lut.astype(image.dtype)[image]


def clahe(image):
    tool = cv2.createCLAHE(clipLimit=2.0, tileGridSize=(8, 8))
    if image.ndim == 2:
        return tool.apply(image)
    ycrcb = cv2.cvtColor(image, cv2.COLOR_RGB2YCrCb)
    ycrcb[:, :, 0] = tool.apply(ycrcb[:, :, 0])
    return cv2.cvtColor(ycrcb, cv2.COLOR_YCrCb2RGB)


TABLE1 = {2: (0, 63), 1: (64, 127), 4: (128, 191), 3: (192, 255)}


def zones(image, labels):
    gray = gray_of(image)
    scale = 257 if gray.dtype == np.uint16 else 1
    out = gray.copy()
    top = max_of(gray)
    for label, (lo, hi) in TABLE1.items():
        m = labels == label
        out[m] = (lo * scale + np.round(gray[m] * ((hi - lo) * scale / top))).astype(gray.dtype)
    return out


def segment(image, threshold, element, min_size=30):
    mask = cv2.compare(gray_of(image), threshold, cv2.CMP_LE)
    mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, element)
    mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, element)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    keep = np.where(stats[:, cv2.CC_STAT_AREA] >= min_size, 255, 0).astype(np.uint8)
    keep[0] = 0
    return keep[labels]


def merge(image, mask, index=1):
    out = image.copy()
    if out.ndim == 2:
        out[mask > 0] = 0
    else:
        out[mask > 0] = (255, 0, 0) if index % 2 == 1 else (255, 255, 0)
    return out


def chain(image, threshold, element):
    filtered = cv2.medianBlur(image, 3)
    enhanced = stretch(filtered)
    mask = segment(enhanced, threshold, element)
    return merge(enhanced, mask)


def timed(fn, repeat):
    fn()  # warm-up
    samples = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - start)
    return float(np.median(samples))


def main(argv):
    repeat = 30
    if "--repeat" in argv:
        i = argv.index("--repeat")
        repeat = int(argv[i + 1])
        argv = argv[:i] + argv[i + 2:]
    cv2.setNumThreads(1)
    element = disk(3)
    results = {}
    for spec, threshold in zip(argv[0::2], argv[1::2]):
        shape, path = spec.split("=", 1)
        threshold = int(threshold)
        image = cv2.imread(path, cv2.IMREAD_UNCHANGED)
        if image is None:
            sys.exit(f"opencv_peer: cannot read {path}")
        if image.ndim == 3:
            image = cv2.cvtColor(image, cv2.COLOR_BGR2RGB)
        labels = (1 + 4 * np.arange(image.shape[0]) // image.shape[0]).astype(np.uint8)
        labels = np.repeat(labels[:, None], image.shape[1], axis=1)
        mask = segment(image, threshold, element)
        ops = {
            "Median": lambda: cv2.medianBlur(image, 3),
            "ContrastStretch": lambda: stretch(image),
            "Clahe": lambda: clahe(image),
            "Zones": lambda: zones(image, labels),
            "SuggestThreshold": lambda: cv2.threshold(gray_of(image), 0, max_of(image),
                                                      cv2.THRESH_BINARY | cv2.THRESH_OTSU),
            "Segment": lambda: segment(image, threshold, element),
            "Merge": lambda: merge(image, mask),
            "Chain": lambda: chain(image, threshold, element),
        }
        for name, fn in ops.items():
            results[f"{name}/{shape}"] = timed(fn, repeat)
    print(json.dumps(results))


if __name__ == "__main__":
    main(sys.argv[1:])
