# microvold configuration: every key, its default and its unit. Unknown keys are an error that
# names the key, so a typo never silently falls back to a default. Check a file with
#   microvold --config FILE --check-config
# Command-line options (--data-dir, --socket, --log-level) override the file.

# Where the catalog (catalog.sqlite) and the slice files (sessions/<id>/raw/NNNN.tif) live.
# Required (here or as --data-dir).
data_dir: /var/lib/microvol

# The Unix socket microvold serves its gRPC API on, mode 0660 (its permissions are the access
# control). Empty: <data_dir>/microvold.sock. As a system service: /run/microvol/microvold.sock.
socket: ""

# Log verbosity: trace, debug, info, warn, error or off.
log_level: info

# Bounds on work in flight; beyond them requests get RESOURCE_EXHAUSTED instead of memory.
# Renders at once (each one is itself parallel over all cores): 1..64.
render_threads: 2
# Renders, exports and slice views (preview, zones, blink, processed images) waiting: 1..10000.
render_backlog: 32
# Capture requests waiting for their camera: 1..10000.
capture_backlog: 16
# Committed slices waiting for processing, per session (beyond: stored, processed at the next
# start): 1..1000000.
processing_queue: 4096
# Most samples one render may take, in 10^9 (the image's pixels times the volume's diagonal in
# steps, before empty-space skipping): a costlier render is refused RESOURCE_EXHAUSTED before it
# starts. 16 is a minute or two of a 2-core station: 1..1000000.
render_max_gigasamples: 16
# Largest PLY/STL mesh an export makes unless the request allows more (allow_large; the CLI's
# --allow-large), MiB, estimated before it is made: a larger one is refused with its estimate
# and nothing is written: 1..1000000.
mesh_max_mbytes: 1024
# Memory every session's live volume may hold together, MiB; 0: a quarter of what microvold may
# take, the machine's memory or its control group's limit (a unit's MemoryMax), whichever is
# lower. A volume whose next slice would not fit goes down a resolution level (each side halved,
# every section kept; at most 1/32) and renders and exports say which level they come from; full
# resolution stays in the slice store. The OME-Zarr store Render last read (store_path) takes
# its share too. 0..100000000.
volume_memory_mbytes: 0

# Remote access (off while tcp_listen is empty): the same API on a TCP address, only with TLS
# and bearer tokens; plaintext TCP is refused at startup. See docs/remote-access.md.
# HOST:PORT to listen on, e.g. 0.0.0.0:7443.
tcp_listen: ""
# PEM certificate chain and private key of this daemon (needed with tcp_listen).
tls_cert: ""
tls_key: ""
# YAML file of hashed tokens with their roles (viewer or operator); `microvol token` makes
# entries. Needed with tcp_listen.
token_file: ""

# The browser interface (off while web_listen is empty): microvold serves the page and an
# HTTP/JSON gateway to the same API on HOST:PORT; every browser logs in with a token from
# token_file (viewer or operator, as over TLS). Plain HTTP only on a loopback address
# (127.0.0.1:8080; reach it from elsewhere through `ssh -L`); any other address needs tls_cert
# and tls_key and serves HTTPS. See docs/web.md.
web_listen: ""
# It also serves the OME-Zarr stores beneath export_roots read-only at
# /zarr/<absolute path of the store>/... (CORS, range requests) for viewers on other machines,
# to any token; true: without a token (read-only), for viewers that cannot send one.
web_public_zarr: false

# What clients may name on this host. Absolute directories; a path is allowed when it lies
# beneath one of them after resolving `..` and symlinks, and a refusal (PERMISSION_DENIED) does
# not say whether the path exists. Command-line options --export-root / --replay-root (each
# repeatable) override these lists.
# Where ExportZarr (and `microvol export --session N -o X.ome.zarr`) may write stores, and
# where Render may read them (store_path, `microvol render --store`: a batch reconstruction on
# shared storage, read at the finest level volume_memory_mbytes has room for).
# Empty: <data_dir>/exports.
export_roots: []
# Where replay cameras (camera URI replay:PATH) may read files. Empty: <data_dir>/replay.
# V4L2 cameras must be video nodes (/dev/videoN); GigE Vision and libcamera URIs name cameras.
replay_roots: []
