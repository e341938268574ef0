"""An OME-Zarr store read over HTTP the way napari and other fsspec clients read it, compared
with the same store read from disk: every level's array equal, the metadata equal.

usage: zarr_http_check.py STORE_URL TOKEN STORE_PATH   (TOKEN "-": none)
"""

import sys

import numpy
import zarr

url, token, path = sys.argv[1:4]
headers = {} if token == "-" else {"Authorization": f"Bearer {token}"}
remote = zarr.open_group(zarr.storage.FSStore(url, client_kwargs={"headers": headers}), mode="r")
local = zarr.open_group(path, mode="r")
assert remote.attrs.asdict() == local.attrs.asdict(), "metadata differ"
levels = [d["path"] for d in local.attrs["multiscales"][0]["datasets"]]
for level in levels:
    a, b = remote[level][...], local[level][...]
    assert a.shape == b.shape and numpy.array_equal(a, b), f"level {level} differs"
print(f"ok: {len(levels)} levels, level 0 {local[levels[0]].shape}")
