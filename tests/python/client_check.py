#!/usr/bin/env python3
"""Exercises clients/python against a running microvold (started by
tests/integration/python_client_test.cpp): info, sessions, watch, render (and a refused render),
export as OME-TIFF and PLY, and an OME-Zarr export, each checked with an independent reader;
then the session's processing (registration rules) set, and a bad rule refused.

usage: client_check.py SOCKET SESSION SLICES OUT_DIR
"""
import os
import struct
import sys

import grpc
import meshio
import tifffile
import zarr

from microvol_client import Client


def png_size(data):
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
    width, height = struct.unpack(">II", data[16:24])
    return width, height


def main():
    socket, session, slices, out = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
    with Client(socket, client="client-check") as c:
        info = c.info()
        assert info["api_version"] == "v1", info
        assert "drebin" in info["classifiers"], info
        assert any(int(s["id"]) == session for s in c.sessions())

        # Subscribe first ("watching" means it stands), then read the state: no event is missed.
        events = c.watch(session)
        assert next(events)["kind"] == "watching"
        state = next(s for s in c.sessions() if int(s["id"]) == session)
        done = int(state.get("volume_slices", 0))
        while done < slices:
            e = next(events)
            if e["kind"] == "volume":
                done = int(e["count"])
        events.close()

        png = c.render(session, width=200, height=120, classifier="drebin", azimuth_deg=30)
        assert png_size(png) == (200, 120), png_size(png)
        try:
            c.render(session, classifier="mip")
            raise AssertionError("a render with classifier 'mip' was accepted")
        except grpc.RpcError as e:
            assert e.code() == grpc.StatusCode.INVALID_ARGUMENT, e.code()
            assert "mip" in e.details(), e.details()

        tiff = os.path.join(out, "py.ome.tif")
        result = c.export(session, tiff)
        assert result["bytes"] == os.path.getsize(tiff), result
        # C, Z, Y, X: the density and the RGB sections' colours (OME-TIFF channels).
        assert tifffile.imread(tiff).shape[:2] == (4, slices), tifffile.imread(tiff).shape

        ply = os.path.join(out, "py.ply")
        c.export(session, ply, format="ply", level=200)
        mesh = meshio.read(ply)
        assert len(mesh.cells_dict["triangle"]) > 100

        store = os.path.abspath(os.path.join(out, "py.ome.zarr"))
        progress = list(c.export_zarr(session, store))
        assert int(progress[-1]["slices"]) == slices, progress
        assert zarr.open_group(store, mode="r")["0"].shape[0] == slices

        # The registration rules of the session; a rule out of range is refused, naming it.
        changed = c.set_processing(session, registration="rigid", max_skew=0.1, mirror=False)
        assert changed["processing"]["registration"] == "rigid", changed
        assert changed["processing"]["max_skew"] == 0.1, changed
        assert changed["processing"]["mirror"] is False, changed
        assert changed["processing"]["max_scale"] == 1.25, changed  # not given: the default
        try:
            c.set_processing(session, min_scale=0)
            raise AssertionError("a minimum scale of 0 was accepted")
        except grpc.RpcError as e:
            assert e.code() == grpc.StatusCode.INVALID_ARGUMENT, e.code()
            assert "minimum scale" in e.details(), e.details()
        # The paper's chain: nuclei segmentation (no threshold: Otsu on the first slice, then
        # recorded) and tissue zones, given as plain dicts.
        chain = c.set_processing(session, segmentation={"min_size": 20}, zones={})
        assert chain["processing"]["segmentation"]["min_size"] == 20, chain
        assert "zones" in chain["processing"], chain
    print("ok")


if __name__ == "__main__":
    main()
