#!/usr/bin/python3
"""Writes an image as an Aperio-style SVS, the way a slide scanner lays one out, for the
whole-slide tests: tiled RGB levels in successive TIFF directories (each a fixed downsample of
the one before, reduced by OpenCV's area averaging), a stripped thumbnail as the second
directory, and the scanner's metadata (objective, pixel size) in the first directory's
ImageDescription, from which OpenSlide's Aperio reader takes them.

usage: make_aperio_slide.py INPUT.png OUTPUT.svs --mpp 0.25 --objective 40
       [--scale 4] [--downsample 4] [--levels 3] [--tile 256]
"""
import argparse

import cv2
import numpy
import tifffile


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("input")
    parser.add_argument("output")
    parser.add_argument("--mpp", type=float, required=True)
    parser.add_argument("--objective", type=float, required=True)
    parser.add_argument("--scale", type=float, default=1.0, help="enlarge the input first")
    parser.add_argument("--downsample", type=int, default=4)
    parser.add_argument("--levels", type=int, default=3)
    parser.add_argument("--tile", type=int, default=256)
    args = parser.parse_args()

    image = cv2.imread(args.input, cv2.IMREAD_COLOR)
    if image is None:
        raise SystemExit(f"{args.input}: cannot read")
    image = numpy.ascontiguousarray(image[:, :, ::-1])  # RGB
    if args.scale != 1.0:
        image = cv2.resize(image, None, fx=args.scale, fy=args.scale,
                           interpolation=cv2.INTER_CUBIC)
    height, width = image.shape[:2]
    levels = [image]
    for _ in range(1, args.levels):
        last = levels[-1]
        levels.append(cv2.resize(last, (last.shape[1] // args.downsample,
                                        last.shape[0] // args.downsample),
                                 interpolation=cv2.INTER_AREA))
    header = "Aperio Image Library v12.0.15 \r\n"
    tile = (args.tile, args.tile)
    with tifffile.TiffWriter(args.output) as tif:
        tif.write(levels[0], tile=tile, photometric="rgb", compression="zlib", metadata=None,
                  description=(f"{header}{width}x{height} [0,0 {width}x{height}] "
                               f"({args.tile}x{args.tile}) RAW|AppMag = {args.objective:g}|"
                               f"MPP = {args.mpp:g}"))
        thumbnail = cv2.resize(image, (max(1, width // 32), max(1, height // 32)),
                               interpolation=cv2.INTER_AREA)
        tif.write(thumbnail, photometric="rgb", metadata=None,
                  description=f"{header}{width}x{height} -> {thumbnail.shape[1]}x"
                              f"{thumbnail.shape[0]} - ")
        for level in levels[1:]:
            tif.write(level, tile=tile, photometric="rgb", compression="zlib", metadata=None,
                      description=f"{header}{width}x{height} -> {level.shape[1]}x"
                                  f"{level.shape[0]} - ")


if __name__ == "__main__":
    main()
