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
