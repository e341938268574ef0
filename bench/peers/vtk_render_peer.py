#!/usr/bin/env python3
"""Peer for bench/render_bench.cpp: VTK's vtkFixedPointVolumeRayCastMapper (Debian python3-vtk9)
renders the same OME-TIFF volume at the same settings: image size, camera orbit, sample
distance (step x smallest spacing), shading (ambient/diffuse/specular/power), thread count,
AutoAdjustSampleDistances off, and the density classifier's opacity and colour curves sampled
into VTK transfer functions (scalar opacity unit distance = one voxel of the smallest spacing,
as microvol's opacities are per unit step). Run under xvfb-run. Prints one JSON object with the
median render time over --repeat renders, rotating the camera 1 degree each, after one warm-up
render (VTK computes its gradient cache there, as microvol prepares its block grid once).

usage: xvfb-run -a python3 vtk_render_peer.py VOLUME.ome.tif [--size 512] [--threads 2]
       [--repeat 5] [--step 1] [--exp-constant 200] [--opacity-scale 0.5]
       [--l-inf 20 --l-sup 200 --l 120]   (a fitted classifier: microvol render's report)
"""
import argparse
import json
import math
import statistics
import time

import numpy as np
import tifffile
import vtk
from vtk.util import numpy_support


def density(f, l_inf=20.0, l_sup=200.0, l=120.0, constant=10.0, scale=1.0):
    # microvol's density classifier (pipeline/render/classifier.h), same defaults.
    if f < l_inf:
        d = 1.0
    elif f < l_sup:
        d = (l_sup - f) / abs(l_sup - l_inf)
    else:
        d = 0.0
    a = 1.0 if f <= 1.0 else math.exp(-f * f / (constant * l / 2.0))
    return d, scale * d * a


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("volume")
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--step", type=float, default=1.0)
    ap.add_argument("--l-inf", type=float, default=20.0)
    ap.add_argument("--l-sup", type=float, default=200.0)
    ap.add_argument("--l", type=float, default=120.0)
    ap.add_argument("--exp-constant", type=float, default=10.0)
    ap.add_argument("--opacity-scale", type=float, default=1.0)
    ap.add_argument("--azimuth", type=float, default=30.0)
    ap.add_argument("--elevation", type=float, default=20.0)
    ap.add_argument("--screenshot", default="")
    args = ap.parse_args()

    with tifffile.TiffFile(args.volume) as f:
        data = f.asarray()  # (z, y, x), or (z, c, y, x) with colour or label channels
        if f.series[0].axes == "ZCYX":
            data = data[:, 0]  # the density channel, the one microvol renders
        px = tifffile.xml2dict(f.ome_metadata)["OME"]["Image"]["Pixels"]
    spacing = (float(px["PhysicalSizeX"]), float(px["PhysicalSizeY"]), float(px["PhysicalSizeZ"]))
    image = vtk.vtkImageData()
    image.SetDimensions(data.shape[2], data.shape[1], data.shape[0])
    image.SetSpacing(*spacing)
    image.GetPointData().SetScalars(
        numpy_support.numpy_to_vtk(np.ascontiguousarray(data).ravel(), deep=True,
                                   array_type=vtk.VTK_UNSIGNED_CHAR))

    opacity = vtk.vtkPiecewiseFunction()
    colour = vtk.vtkColorTransferFunction()
    for level in range(256):
        d, a = density(level, l_inf=args.l_inf, l_sup=args.l_sup, l=args.l,
                       constant=args.exp_constant, scale=args.opacity_scale)
        opacity.AddPoint(level, a)
        g = d * 0.25 + (1 - d) * 0.85
        colour.AddRGBPoint(level, g, g, g)
    prop = vtk.vtkVolumeProperty()
    prop.SetScalarOpacity(opacity)
    prop.SetColor(colour)
    prop.SetInterpolationTypeToLinear()
    prop.ShadeOn()
    prop.SetAmbient(0.35)
    prop.SetDiffuse(0.65)
    prop.SetSpecular(0.3)
    prop.SetSpecularPower(20.0)
    smallest = min(spacing)
    prop.SetScalarOpacityUnitDistance(smallest)

    mapper = vtk.vtkFixedPointVolumeRayCastMapper()
    mapper.SetInputData(image)
    mapper.SetAutoAdjustSampleDistances(0)
    mapper.SetSampleDistance(args.step * smallest)
    mapper.SetNumberOfThreads(args.threads)
    volume = vtk.vtkVolume()
    volume.SetMapper(mapper)
    volume.SetProperty(prop)

    renderer = vtk.vtkRenderer()
    renderer.AddVolume(volume)
    renderer.SetBackground(0, 0, 0)
    window = vtk.vtkRenderWindow()
    window.SetOffScreenRendering(1)
    window.SetSize(args.size, args.size)
    window.AddRenderer(renderer)
    renderer.ResetCamera()
    camera = renderer.GetActiveCamera()
    camera.ParallelProjectionOn()
    camera.Azimuth(args.azimuth)
    camera.Elevation(args.elevation)
    renderer.ResetCameraClippingRange()
    window.Render()  # warm-up: gradient and min/max caches
    times = []
    for _ in range(args.repeat):
        camera.Azimuth(1.0)
        renderer.ResetCameraClippingRange()
        start = time.perf_counter()
        window.Render()
        times.append((time.perf_counter() - start) * 1e3)
    if args.screenshot:
        grab = vtk.vtkWindowToImageFilter()
        grab.SetInput(window)
        grab.Update()
        writer = vtk.vtkPNGWriter()
        writer.SetFileName(args.screenshot)
        writer.SetInputConnection(grab.GetOutputPort())
        writer.Write()
    print(json.dumps({"median_ms": statistics.median(times), "renders": args.repeat,
                      "size": args.size, "threads": args.threads}))


if __name__ == "__main__":
    main()
