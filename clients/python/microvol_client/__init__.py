"""A small Python client for microvold, over its gRPC API (proto/microvol/v1/microvol.proto).

    from microvol_client import Client
    with Client("/run/microvol/microvold.sock") as c:      # the local Unix socket
        print(c.info())
        png = c.render(1, width=512, height=512, classifier="drebin", azimuth_deg=30)

    Client("scope.lab:7443", token="...", ca="ca.pem")       # remote: TLS and a bearer token

The generated stubs (microvol/v1/microvol_pb2*.py) come from the build: put build/clients/python
on PYTHONPATH (the build copies this package there too). Errors are grpc.RpcError with the
daemon's status code and message (e.g. INVALID_ARGUMENT "render: classifier 'mip' is unknown").
"""

import os
import tempfile

import grpc
from google.protobuf.json_format import MessageToDict

from microvol.v1 import microvol_pb2 as v1
from microvol.v1 import microvol_pb2_grpc as v1_grpc

__all__ = ["Client"]


def _as_dict(message):
    return MessageToDict(message, preserving_proto_field_name=True)


class Client:
    """One connection to microvold.

    target: a Unix socket path (or "unix:PATH"), or "HOST:PORT" for the TLS listener.
    token: the bearer token for the TLS listener (ignored on the Unix socket).
    ca: PEM file of the certificate authority that signed the daemon's certificate (TLS).
    client: the name microvold records for this client (capture leases are per client).
    """

    def __init__(self, target, token=None, ca=None, client="python"):
        self._metadata = [("microvol-client", client)]
        if target.startswith("unix:") or target.startswith("/") or os.path.exists(target):
            path = target[len("unix:"):] if target.startswith("unix:") else target
            self._channel = grpc.insecure_channel("unix:" + os.path.abspath(path))
        else:
            root = open(ca, "rb").read() if ca else None
            self._channel = grpc.secure_channel(target, grpc.ssl_channel_credentials(root))
            if token:
                self._metadata.append(("authorization", "Bearer " + token))
        self._stub = v1_grpc.MicrovolStub(self._channel)

    def close(self):
        self._channel.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def info(self):
        """The daemon's versions, drivers, classifiers and data directory."""
        return _as_dict(self._stub.GetServerInfo(v1.GetServerInfoRequest(),
                                                 metadata=self._metadata, timeout=10))

    def sessions(self):
        """Every session with its live processing state, as dicts."""
        response = self._stub.ListSessions(v1.ListSessionsRequest(), metadata=self._metadata,
                                           timeout=10)
        return [_as_dict(s) for s in response.sessions]

    def set_processing(self, session, **parameters):
        """Replaces a session's processing parameters and rebuilds its volume; `parameters` are
        ProcessingParameters fields (median, contrast, registration, min_scale, max_scale,
        max_anisotropy, max_skew, mirror, accept_score, segmentation, zones); those not given
        get their defaults. segmentation and zones take dicts of their fields, e.g.
        segmentation={"min_size": 20} (threshold unset: Otsu on the first slice, recorded),
        zones={"table_json": open("zones.json").read()} or zones={} (each outline's table).
        Returns the session as a dict."""
        request = v1.SetProcessingRequest(session_id=session,
                                          processing=v1.ProcessingParameters(**parameters))
        return _as_dict(self._stub.SetProcessing(request, metadata=self._metadata, timeout=30))

    def render(self, session, timeout=120, **parameters):
        """PNG bytes of the session's newest volume; `parameters` are RenderParameters fields
        (width, height, azimuth_deg, elevation_deg, classifier, shading, ...)."""
        request = v1.RenderRequest(session_id=session,
                                   parameters=v1.RenderParameters(**parameters))
        return self._stub.Render(request, metadata=self._metadata, timeout=timeout).png

    def export(self, session, path, format="ome-tiff", timeout=600, **mesh):
        """Writes the session's newest volume to `path` on this machine (OME-TIFF, or a PLY/STL
        mesh: `mesh` holds MeshParameters fields: source, level, inside, label). The file
        appears complete or not at all. Returns {"bytes", "volume_version"}."""
        request = v1.ExportRequest(session_id=session, format=format,
                                   mesh=v1.MeshParameters(**mesh))
        directory = os.path.dirname(os.path.abspath(path))
        fd, temp = tempfile.mkstemp(dir=directory, prefix=".microvol-export-")
        received = total = version = 0
        try:
            with os.fdopen(fd, "wb") as out:
                for chunk in self._stub.Export(request, metadata=self._metadata,
                                               timeout=timeout):
                    out.write(chunk.data)
                    received += len(chunk.data)
                    total, version = chunk.total_bytes, chunk.volume_version
                out.flush()
                os.fsync(out.fileno())
            if received != total:
                raise IOError(f"{path}: received {received} of {total} bytes")
            os.replace(temp, path)
        except BaseException:
            if os.path.exists(temp):
                os.unlink(temp)
            raise
        return {"bytes": received, "volume_version": version}

    def export_zarr(self, session, path, live=False, until_slices=0, chunk=0):
        """Has microvold write an OME-Zarr store at `path` (absolute, on the daemon's host);
        yields a progress dict per update (slices, volume_version, rewritten, append_ms)."""
        request = v1.ExportZarrRequest(session_id=session, path=path, live=live,
                                       until_slices=until_slices, chunk=chunk)
        for progress in self._stub.ExportZarr(request, metadata=self._metadata):
            yield _as_dict(progress)

    def watch(self, session=0, timeout=None):
        """Yields the daemon's events (dicts with serial, kind, session_id, ...) as they happen;
        the first is "watching". Stop iterating (or close the client) to end it."""
        for event in self._stub.WatchEvents(v1.WatchEventsRequest(session_id=session),
                                            metadata=self._metadata, timeout=timeout):
            yield _as_dict(event)
