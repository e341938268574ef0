#!/usr/bin/env python3
"""Exercises clients/python against a running microvold (started by
tests/integration/python_client_test.cpp): info, sessions, watch, render (and a refused render),
export as OME-TIFF and PLY, and an OME-Zarr export, each checked with an independent reader;
then the session's processing (registration rules) set, and a bad rule refused; then every
other RPC on a session of its own (check_every_rpc).

usage: client_check.py SOCKET SESSION SLICES OUT_DIR CAMERA_URI
"""
import io
import json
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


def wait_for_volume(c, session, slices):
    """Until the session's volume holds `slices` slices (subscribed before reading the state)."""
    events = c.watch(session)
    assert next(events)["kind"] == "watching"
    done = c.session(session).get("volume_slices", 0)
    while done < slices:
        e = next(events)
        if e["kind"] == "volume":
            done = e["count"]
    events.close()


def edit_and_wait(c, session, edit):
    """Runs `edit` (a call that makes the daemon publish one new volume: a processed import, a
    re-stack, a rebuild) and returns its result once that volume is out. Subscribed and read
    before the edit, with nothing else in flight: the first newer version is the edit's."""
    events = c.watch(session)
    assert next(events)["kind"] == "watching"
    before = c.session(session)["volume_version"]
    result = edit()
    while True:
        e = next(events)
        if e["kind"] == "volume" and e["volume_version"] > before:
            break
    events.close()
    return result


def check_every_rpc(c, camera):
    """Each RPC the first part does not call, through the client, with plain Python values
    (ints as ints) and numpy arrays checked against tifffile's reading of the same bytes."""
    assert isinstance(c.cameras(), list)
    s = c.create_session("python series", pixel_size=4, thickness=50, camera=camera,
                         camera_settings={"format": "Mono8"})
    sid = s["id"]
    assert isinstance(sid, int) and s["camera_settings"]["format"] == "Mono8", s
    assert c.session(sid)["specimen"] == "python series"
    assert c.set_camera(sid, format="RGB8")["camera_settings"]["format"] == "RGB8"
    updated = c.update_camera(sid, exposure=5000)["camera_settings"]  # only the exposure
    assert updated["format"] == "RGB8" and updated["exposure_us"] == 5000, updated
    assert c.update_camera(sid, exposure=None)["camera_settings"]["exposure_us"] == 0
    try:
        c.update_camera(sid, shutter=1)
        raise AssertionError("an unknown camera setting was accepted")
    except TypeError as e:
        assert "shutter" in str(e), e

    frames = c.preview(sid, max_side=200, as_array=True)
    look = next(frames)
    frames.close()
    assert max(look["jpeg"].shape[:2]) == 200 and look["camera_width"] > 200, look["jpeg"].shape
    first = c.capture(sid, thickness=7, notes="first")
    assert first["sequence"] == look["sequence"]  # the replay's preview showed this section
    assert first["index"] == 0 and first["thickness_um"] == 7 and first["notes"] == "first", first
    assert isinstance(first["capture_time_ns"], int) and isinstance(first["sequence"], int)
    c.capture(sid)
    wait_for_volume(c, sid, 2)  # each edit below then waits for its own volume
    raw = c.get_slice(sid, 0, image="raw")
    assert raw["slice"]["id"] == first["id"] and isinstance(raw["image"], bytes)
    reference = tifffile.imread(io.BytesIO(raw["image"]))  # an independent decoder
    pixels = c.get_slice(sid, 0, image="raw", as_array=True)["image"]
    assert pixels.shape == reference.shape and (pixels == reference).all(), pixels.shape
    assert pixels.shape[2] == 3  # RGB8, as set

    imported = edit_and_wait(
        c, sid, lambda: c.import_slice(sid, raw["image"], thickness=9, name="again.tif"))
    assert imported["index"] == 2 and imported["thickness_um"] == 9, imported
    updated = edit_and_wait(c, sid, lambda: c.update_slice(sid, 1, thickness=8, notes="edited"))
    assert updated["thickness_um"] == 8 and updated["notes"] == "edited", updated
    assert c.update_slice(sid, 1)["thickness_um"] == 8  # nothing given: nothing changes
    ids = [x["id"] for x in c.slices(sid)]
    order = [ids[1], ids[0], ids[2]]
    assert [x["id"] for x in edit_and_wait(c, sid, lambda: c.reorder_slices(sid, order))] == order
    assert [x["id"] for x in edit_and_wait(c, sid, lambda: c.reorder_slices(sid, ids))] == ids

    h, w = reference.shape[:2]
    preview = c.preview_segmentation(sid, 0, min_size=5, as_array=True)
    assert preview["png"].shape[:2] == (h, w) and preview["threshold_suggested"], preview.keys()
    assert isinstance(preview["objects"], int) and isinstance(preview["threshold"], int)
    x0, x1, y0, y1 = w * 0.25, w * 0.75, h * 0.25, h * 0.75
    square = {"type": "FeatureCollection", "features": [{
        "type": "Feature",
        "geometry": {"type": "Polygon",
                     "coordinates": [[[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]]]},
        "properties": {"classification": {"name": "region1"}}}]}
    zoned = c.map_zones(sid, 0, geojson=json.dumps(square), as_array=True)
    labels = zoned["labels_png"]
    assert labels.shape[:2] == (h, w) and labels[h // 2, w // 2] == 1 and labels[0, 0] == 0

    # The second reorder's rebuild is out: slice 1's stored transform is final until the nudge.
    registration = c.registration(sid, 1)
    assert registration["index"] == 1 and registration["provenance"] in ("automatic", "manual")
    tx = json.loads(registration["transform_json"])["matrix"][0][2]
    nudged = c.set_transform(sid, 1, tx=2)
    assert abs(json.loads(nudged["transform_json"])["matrix"][0][2] - tx - 2) < 1e-9, nudged
    assert nudged["provenance"] == "manual"
    blink = c.blink(sid, 1, mode="difference", as_array=True)
    assert blink.ndim >= 2 and blink.shape[0] > 0
    image = c.render(sid, width=64, height=48, as_array=True)
    assert image.shape == (48, 64, 4), image.shape
    wait_for_volume(c, sid, 3)
    volume = c.volume_array(sid)
    assert volume.ndim == 4 and volume.shape[1] == 3, volume.shape  # c, z = 3 slices, y, x

    # Continuous capture from a notebook: started, one slice committed, stopped with a summary.
    events = c.watch(sid)
    assert next(events)["kind"] == "watching"
    c.start_capture(sid, thickness=5)
    while next(events)["kind"] != "committed":
        pass
    events.close()
    summary = c.stop_capture(sid)
    assert summary["captured"] >= 1 and isinstance(summary["captured"], int), summary


def main():
    socket, session, slices, out = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
    camera = sys.argv[5]
    with Client(socket, client="client-check") as c:
        info = c.info()
        assert info["api_version"] == "v1", info
        assert "drebin" in info["classifiers"], info
        assert any(s["id"] == session for s in c.sessions())

        # Subscribe first ("watching" means it stands), then read the state: no event is missed.
        events = c.watch(session)
        assert next(events)["kind"] == "watching"
        state = next(s for s in c.sessions() if s["id"] == session)
        done = state.get("volume_slices", 0)
        while done < slices:
            e = next(events)
            if e["kind"] == "volume":
                done = e["count"]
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
        # Full resolution: the daemon's default memory budget holds these sections.
        assert result["volume_level"] == 0, result
        state = c.session(session)
        assert state["volume_level"] == 0 and state["volume_bytes"] > 0, state
        # Z, C, Y, X (pages in XYCZT order): the density and the RGB sections' colours.
        with tifffile.TiffFile(tiff) as read:
            assert read.series[0].axes == "ZCYX", read.series[0].axes
            assert read.series[0].shape[:2] == (slices, 4), read.series[0].shape

        ply = os.path.join(out, "py.ply")
        c.export(session, ply, format="ply", level=200)
        mesh = meshio.read(ply)
        assert len(mesh.cells_dict["triangle"]) > 100
        coarse = os.path.join(out, "py-coarse.ply")
        c.export(session, coarse, format="ply", level=200, decimate=4, allow_large=True)
        fewer = len(meshio.read(coarse).cells_dict["triangle"])
        assert 0 < fewer < len(mesh.cells_dict["triangle"]) / 4, fewer

        store = os.path.abspath(os.path.join(out, "py.ome.zarr"))
        progress = list(c.export_zarr(session, store))
        assert progress[-1]["slices"] == slices, progress
        assert zarr.open_group(store, mode="r")["0"].shape[0] == slices
        # The daemon renders the store it wrote as it renders the live volume it came from.
        view = dict(width=72, height=60, azimuth_deg=40, elevation_deg=10)
        live = c.render(session, reply=True, **view)
        stored = c.render_store(store, reply=True, **view)
        assert stored.volume_level == 0 and stored.volume_version == 0, stored.volume_level
        assert live.volume_version == progress[-1]["volume_version"], (
            "the live volume changed after its export", live.volume_version, progress[-1])
        assert stored.classifier_json == live.classifier_json, (stored.classifier_json,
                                                                live.classifier_json)
        assert (c.render_store(store, as_array=True, **view) == c.render(
            session, as_array=True, **view)).all(), "store and live renders differ"
        assert png_size(stored.png) == png_size(live.png) == (72, 60)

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
        # An update changes only what it names: the chain above stays, then so does the update.
        kept = c.update_processing(session, median=5, registration="rigid",
                                   segmentation={"disk_diameter": 5})
        p = kept["processing"]
        assert p["median"] == 5 and p["registration"] == "rigid", p
        assert p["segmentation"]["min_size"] == 20 and p["segmentation"]["disk_diameter"] == 5, p
        assert "zones" in p, p
        off = c.update_processing(session, zones=None)["processing"]
        assert "zones" not in off and off["segmentation"]["min_size"] == 20, off
        assert off["median"] == 5 and off["registration"] == "rigid", off
        try:
            c.update_processing(session, median=4)
            raise AssertionError("an even median was accepted")
        except grpc.RpcError as e:
            assert e.code() == grpc.StatusCode.INVALID_ARGUMENT, e.code()
        assert c.session(session)["processing"]["median"] == 5  # the refused update changed nothing

        check_every_rpc(c, camera)
    print("ok")


if __name__ == "__main__":
    main()
