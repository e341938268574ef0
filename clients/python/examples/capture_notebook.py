# %% [markdown]
# # A capture session from a notebook
# Cells for Jupyter (or run as a script): a session on a camera, its settings, slices captured
# and imported, the paper's segmentation previewed, a registration nudged, and the live volume
# as numpy arrays. Run with PYTHONPATH=build/clients/python and microvold on its socket:
#
#     python3 clients/python/examples/capture_notebook.py \
#         --socket /run/microvol/microvold.sock --camera replay:/srv/sections/brain
# %%
import argparse
import json

from microvol_client import Client

ap = argparse.ArgumentParser()
ap.add_argument("--socket", default="/run/microvol/microvold.sock")
ap.add_argument("--camera", required=True, help="camera URI, e.g. replay:DIR or aravis:HOST")
args, _ = ap.parse_known_args()
c = Client(args.socket, client="notebook")

# %% A session, asking the camera for 8-bit gray at a fixed exposure.
session = c.create_session("mouse brain", pixel_size=4, thickness=50, camera=args.camera,
                           camera_settings={"format": "Mono8", "exposure_us": 12000})
sid = session["id"]
print(sid, session["camera_settings"])

# %% Cut, mount, capture: three sections (each stored before capture() returns).
for _ in range(3):
    s = c.capture(sid, thickness=50)
    print(s["index"], s["thickness_um"], "µm, exposure", s["exposure_us"], "µs")

# %% Look at the first one as an array, and preview the nuclei at Otsu's threshold.
image = c.get_slice(sid, 0, image="raw", as_array=True)["image"]
preview = c.preview_segmentation(sid, 0, min_size=20, as_array=True)
print(image.shape, image.dtype, "Otsu:", preview["threshold"], "nuclei:", preview["objects"])

# %% Keep that segmentation for the whole session (its volume is rebuilt with it).
c.set_processing(sid, segmentation={"threshold": preview["threshold"], "min_size": 20})

# %% Wait for the volume, then check and correct the registration of slice 1 onto slice 0.
for event in c.watch(sid):
    if event["kind"] == "volume" and event["count"] >= 3:
        break
registration = c.registration(sid, 1)
print(registration["provenance"], registration["score"], registration["needs_review"])
corrected = c.set_transform(sid, 1, tx=-2.0, rotation_deg=0.5)   # the expert's nudge
print(json.loads(corrected["transform_json"])["matrix"])

# %% The volume as numpy (channels, z, y, x) and a render as an RGBA array.
volume = c.volume_array(sid)
render = c.render(sid, width=512, height=512, classifier="drebin", azimuth_deg=30,
                  as_array=True)
print(volume.shape, render.shape)
c.close()
