"""The Python client for microvold: every RPC of its gRPC API (proto/microvol/v1/microvol.proto).

    from microvol_client import Client
    with Client("/run/microvol/microvold.sock") as c:      # the local Unix socket
        s = c.create_session("mouse brain", pixel_size=0.65, thickness=5,
                             camera="replay:/srv/sections/brain")
        c.capture(s["id"], thickness=5)
        image = c.get_slice(s["id"], 0, image="raw", as_array=True)     # numpy
        volume = c.volume_array(s["id"])                                 # numpy (c, z, y, x)
        png = c.render(s["id"], width=512, height=512, classifier="drebin", azimuth_deg=30)
        for event in c.watch(s["id"]):                                   # an iterator
            ...

    Client("scope.lab:7443", token="...", ca="ca.pem")       # remote: TLS and a bearer token

Results are plain Python values: messages as dicts with the .proto's field names, 64-bit
integers as ints, enums as the lower-case strings the CLI uses ("raw", "processed"), bytes as
bytes; unset optional fields are left out. Keyword names follow the CLI where they mean the same
(thickness, pixel_size, camera, exposure, gain, threshold, min_size, disk, ...). Images come as
encoded bytes, or with as_array=True as numpy arrays (decoded by OpenCV: rows, columns[,
channels], RGB order). Errors are grpc.RpcError with the daemon's status code and message (e.g.
INVALID_ARGUMENT "render: classifier 'mip' is unknown").

The generated stubs (microvol/v1/microvol_pb2*.py) come from the build: put build/clients/python
on PYTHONPATH (the build copies this package there too).
"""

import os
import tempfile

import grpc
from google.protobuf.descriptor import FieldDescriptor

from microvol.v1 import microvol_pb2 as v1
from microvol.v1 import microvol_pb2_grpc as v1_grpc

__all__ = ["Client", "to_python"]

_IMAGES = {"none": v1.GetSliceRequest.NONE, "raw": v1.GetSliceRequest.RAW,
           "processed": v1.GetSliceRequest.PROCESSED}


def to_python(message):
    """A message as a dict of plain Python values (see the module's documentation)."""
    out = {}
    for field in message.DESCRIPTOR.fields:
        if field.label == FieldDescriptor.LABEL_REPEATED:
            values = getattr(message, field.name)
            out[field.name] = [_value(field, v) for v in values]
        elif field.has_presence and not message.HasField(field.name):
            continue  # an unset optional field or message
        else:
            out[field.name] = _value(field, getattr(message, field.name))
    return out


def _value(field, value):
    if field.type == FieldDescriptor.TYPE_MESSAGE:
        return to_python(value)
    if field.type == FieldDescriptor.TYPE_ENUM:
        return field.enum_type.values_by_number[value].name.lower()
    return value


def _decode(data):
    """Encoded image bytes (PNG, TIFF, JPEG) as a numpy array, RGB(A) channel order."""
    import cv2  # only where arrays are asked for
    import numpy

    image = cv2.imdecode(numpy.frombuffer(data, dtype=numpy.uint8), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise ValueError("microvol_client: the daemon's image could not be decoded")
    if image.ndim == 3:
        image = cv2.cvtColor(image, cv2.COLOR_BGR2RGB if image.shape[2] == 3 else cv2.COLOR_BGRA2RGBA)
    return image


def _given(**fields):
    """The keyword arguments that were given (not None)."""
    return {k: v for k, v in fields.items() if v is not None}


class Client:
    """One connection to microvold.

    target: a Unix socket path (or "unix:PATH"), or "HOST:PORT" for the TLS listener.
    token: the bearer token for the TLS listener (ignored on the Unix socket).
    ca: PEM file of the certificate authority that signed the daemon's certificate (TLS).
    client: the name microvold records for this client (capture leases are per client).
    timeout: seconds each unary call may take (renders and exports take their own).
    """

    def __init__(self, target, token=None, ca=None, client="python", timeout=30):
        self._metadata = [("microvol-client", client)]
        self._timeout = timeout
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

    def _call(self, method, request, timeout=None):
        return getattr(self._stub, method)(request, metadata=self._metadata,
                                           timeout=timeout or self._timeout)

    # ---- the daemon and its cameras --------------------------------------------------------

    def info(self):
        """The daemon's versions, drivers, classifiers and data directory."""
        return to_python(self._call("GetServerInfo", v1.GetServerInfoRequest()))

    def cameras(self):
        """The cameras microvold's drivers see: dicts with uri, model, serial, formats, ..."""
        return [to_python(c) for c in
                self._call("ListCameras", v1.ListCamerasRequest(), timeout=60).cameras]

    # ---- sessions --------------------------------------------------------------------------

    def create_session(self, specimen, pixel_size, thickness, camera="", stain="",
                       magnification=0, processing=None, camera_settings=None):
        """A new session (one specimen series). pixel_size: µm in the specimen plane;
        thickness: the default section thickness, µm; camera: its URI; processing: a dict of
        ProcessingParameters fields (see set_processing); camera_settings: a dict of
        CameraSettings fields (see set_camera). Returns the session."""
        request = v1.CreateSessionRequest(
            specimen=specimen, stain=stain, magnification=magnification,
            pixel_size_um=pixel_size, default_thickness_um=thickness, camera_uri=camera,
            processing=v1.ProcessingParameters(**(processing or {})),
            camera_settings=v1.CameraSettings(**(camera_settings or {})))
        return to_python(self._call("CreateSession", request))

    def sessions(self):
        """Every session with its live processing state."""
        return [to_python(s) for s in self._call("ListSessions", v1.ListSessionsRequest()).sessions]

    def session(self, session):
        """One session with its live processing state and camera statistics."""
        return to_python(self._call("GetSession", v1.GetSessionRequest(id=session)))

    def set_processing(self, session, **parameters):
        """Replaces a session's processing parameters (all of them, as SetProcessing does;
        update_processing and `microvol session set` change only those named) and rebuilds its
        volume;
        `parameters` are ProcessingParameters fields (median, contrast, registration,
        min_scale, max_scale, max_anisotropy, max_skew, mirror, accept_score, segmentation,
        zones); those not given get their defaults. segmentation and zones take dicts of their fields, e.g.
        segmentation={"min_size": 20} (threshold unset: Otsu on the first slice, recorded),
        zones={"table_json": open("zones.json").read()} or zones={} (each outline's table).
        Returns the session."""
        request = v1.SetProcessingRequest(session_id=session,
                                          processing=v1.ProcessingParameters(**parameters))
        return to_python(self._call("SetProcessing", request))

    def update_processing(self, session, **changes):
        """Changes only the processing parameters named, as `microvol session set` does, and
        rebuilds the volume: the session's parameters are read and the changes written over
        them (another client's change in between is replaced). Fields as set_processing's;
        segmentation and zones take dicts of the fields to change, merged into the group (which
        is switched on); None clears a field: a group switched off, a field back to its default
        (threshold: Otsu). Returns the session."""
        processing = v1.ProcessingParameters()
        processing.CopyFrom(self._call("GetSession", v1.GetSessionRequest(id=session)).processing)
        for name, value in changes.items():
            if value is None:
                processing.ClearField(name)
            elif name in ("segmentation", "zones"):
                group = getattr(processing, name)
                group.SetInParent()
                for field, v in value.items():
                    if v is None:
                        group.ClearField(field)
                    else:
                        setattr(group, field, v)
            else:
                setattr(processing, name, value)
        request = v1.SetProcessingRequest(session_id=session, processing=processing)
        return to_python(self._call("SetProcessing", request))

    def set_camera(self, session, format="", width=0, height=0, frame_rate=0, exposure=0,
                   gain=0):
        """Replaces what the session asks of its camera from its next capture on: pixel format
        (Mono8, Mono16, RGB8; "" the camera's own), size (0 = full), frame rate (/s), exposure
        (µs; 0 = automatic), gain (dB) — all of them, as SetCameraSettings does (update_camera and
        `microvol session camera` change only the settings named). Returns the session."""
        settings = v1.CameraSettings(format=format, width=width, height=height,
                                     frame_rate=frame_rate, exposure_us=exposure, gain_db=gain)
        return to_python(self._call("SetCameraSettings",
                                    v1.SetCameraSettingsRequest(session_id=session,
                                                                settings=settings)))

    def update_camera(self, session, **changes):
        """Changes only the camera settings named (set_camera's names: format, width, height,
        frame_rate, exposure, gain), as `microvol session camera` does: the session's settings
        are read and the changes written over them; None sets one back to the camera's own.
        Returns the session."""
        fields = {"format": "format", "width": "width", "height": "height",
                  "frame_rate": "frame_rate", "exposure": "exposure_us", "gain": "gain_db"}
        unknown = sorted(set(changes) - set(fields))
        if unknown:
            raise TypeError(f"update_camera: unknown settings {unknown} (valid: "
                            f"{', '.join(fields)})")
        settings = v1.CameraSettings()
        settings.CopyFrom(
            self._call("GetSession", v1.GetSessionRequest(id=session)).camera_settings)
        for name, value in changes.items():
            if value is None:
                settings.ClearField(fields[name])
            else:
                setattr(settings, fields[name], value)
        request = v1.SetCameraSettingsRequest(session_id=session, settings=settings)
        return to_python(self._call("SetCameraSettings", request))

    # ---- capture ---------------------------------------------------------------------------

    def capture(self, session, thickness=0, notes="", timeout=60):
        """Captures one slice from the session's camera (stored before this returns);
        thickness 0 = the session's default. Returns the slice."""
        request = v1.CaptureSliceRequest(session_id=session, thickness_um=thickness, notes=notes)
        return to_python(self._call("CaptureSlice", request, timeout=timeout))

    def start_capture(self, session, thickness=0, count=0):
        """Continuous capture: every frame a slice, `count` of them (0 = until stop_capture).
        Returns the session."""
        request = v1.StartCaptureRequest(session_id=session, thickness_um=thickness, count=count)
        return to_python(self._call("StartCapture", request))

    def stop_capture(self, session, timeout=60):
        """Ends continuous capture; returns its summary (captured, dropped, stopped_because)."""
        return to_python(self._call("StopCapture", v1.StopCaptureRequest(session_id=session),
                                    timeout=timeout))

    def preview(self, session, max_side=0, frame_rate=0, quality=0, as_array=False):
        """Yields live frames of the session's camera, not stored (dicts with jpeg — or an
        array with as_array=True — width, height, camera_width, camera_height, sequence,
        time_ns, exposure_us, gain_db); max_side 0 = 640 px, frame_rate 0 = 5 /s. Stop
        iterating to end it. A replay camera's preview shows the section its next capture
        stores."""
        request = v1.PreviewCameraRequest(session_id=session, max_side=max_side,
                                          frame_rate=frame_rate, quality=quality)
        stream = self._stub.PreviewCamera(request, metadata=self._metadata)
        try:
            for frame in stream:
                reply = to_python(frame)
                if as_array:
                    reply["jpeg"] = _decode(reply["jpeg"])
                yield reply
        finally:
            stream.cancel()

    def import_slice(self, session, image, thickness=0, notes="", name=None):
        """Stores an image file (a path, or its bytes) as the session's next slice."""
        if isinstance(image, (str, os.PathLike)):
            name = name or os.path.basename(image)
            with open(image, "rb") as f:
                image = f.read()
        request = v1.ImportSliceRequest(session_id=session, image=image, name=name or "import",
                                        thickness_um=thickness, notes=notes)
        return to_python(self._call("ImportSlice", request, timeout=120))

    # ---- slices ----------------------------------------------------------------------------

    def slices(self, session):
        """The session's slices in order, with their metadata."""
        return [to_python(s) for s in
                self._call("ListSlices", v1.ListSlicesRequest(session_id=session)).slices]

    def get_slice(self, session, index, image="none", as_array=False):
        """One slice: its metadata and, with image="raw" (as captured, TIFF) or "processed"
        (after the session's 2D chain, PNG), its image — bytes in "image", or a numpy array
        with as_array=True."""
        request = v1.GetSliceRequest(session_id=session, index=index, image=_IMAGES[image])
        reply = to_python(self._call("GetSlice", request, timeout=120))
        if as_array and reply.get("image"):
            reply["image"] = _decode(reply["image"])
        return reply

    def update_slice(self, session, index, thickness=None, notes=None, exclude=None):
        """Changes a slice's thickness (µm), notes or exclusion from the volume (`microvol slice
        update`); what is not given stays. Returns the slice."""
        fields = _given(thickness_um=thickness, notes=notes, excluded=exclude)
        request = v1.UpdateSliceRequest(session_id=session, index=index, **fields)
        return to_python(self._call("UpdateSlice", request))

    def reorder_slices(self, session, ids):
        """Puts the session's slices in the order of `ids` (slice ids). Returns the slices."""
        request = v1.ReorderSlicesRequest(session_id=session, slice_ids=list(ids))
        return [to_python(s) for s in self._call("ReorderSlices", request).slices]

    def preview_segmentation(self, session, index, threshold=None, invert=False,
                             channel="", disk=0, min_size=0, mark=0, as_array=False):
        """The nuclei mask over a slice (`microvol preview`); threshold None = Otsu's
        suggestion. Returns png (or an array), threshold, threshold_suggested, objects,
        object_pixels."""
        parameters = v1.SegmentationParameters(invert=invert, channel=channel,
                                               disk_diameter=disk, min_size=min_size,
                                               mark_value=mark, **_given(threshold=threshold))
        request = v1.PreviewSegmentationRequest(session_id=session, index=index,
                                                parameters=parameters)
        reply = to_python(self._call("PreviewSegmentation", request, timeout=120))
        if as_array:
            reply["png"] = _decode(reply["png"])
        return reply

    def map_zones(self, session, index, geojson=None, labels_png=None, table=None, store=False,
                  as_array=False):
        """The slice with its tissue zones (`microvol slice zones`): outlines as GeoJSON text or
        a label PNG's bytes, or neither for the slice's stored ones; table: zone-table JSON
        text (None: the paper's Table 1); store: keep the outlines for the slice. Returns
        zoned_png and labels_png (arrays with as_array=True)."""
        request = v1.MapZonesRequest(session_id=session, index=index, table_json=table or "",
                                     store=store, **_given(geojson=geojson, labels_png=labels_png))
        reply = to_python(self._call("MapZones", request, timeout=120))
        if as_array:
            reply = {k: _decode(v) for k, v in reply.items()}
        return reply

    # ---- registration ----------------------------------------------------------------------

    def registration(self, session, index):
        """How slice `index` maps onto the one before it: transform_json, provenance, score,
        needs_review."""
        return to_python(self._call("GetRegistration",
                                    v1.GetRegistrationRequest(session_id=session, index=index)))

    def set_transform(self, session, index, transform_json=None, **nudge):
        """The expert's correction: a whole transform ({"matrix": [[a, b, tx], [c, d, ty]]} as
        JSON text), or increments to the current one (`nudge`: scale_x, scale_y, rotation_deg,
        skew, tx, ty). Returns the registration."""
        if transform_json is not None:
            request = v1.SetTransformRequest(session_id=session, index=index,
                                             transform_json=transform_json)
        else:
            request = v1.SetTransformRequest(session_id=session, index=index,
                                             nudge=v1.TransformNudge(**nudge))
        return to_python(self._call("SetTransform", request, timeout=120))

    def blink(self, session, index, mode="blend", opacity=0, as_array=False):
        """Slice `index` over its neighbour (blend with opacity, checkerboard, difference): PNG
        bytes, or an array."""
        request = v1.BlinkSlicesRequest(session_id=session, index=index, mode=mode,
                                        opacity=opacity)
        png = self._call("BlinkSlices", request, timeout=120).png
        return _decode(png) if as_array else png

    # ---- the volume ------------------------------------------------------------------------

    def render(self, session, timeout=120, as_array=False, reply=False, **parameters):
        """PNG bytes (or an RGBA array) of the session's newest volume; `parameters` are
        RenderParameters fields (width, height, azimuth_deg, elevation_deg, classifier, shading,
        ...). `reply`: the whole RenderResponse instead (volume_version, volume_level, the
        classifier used, ...)."""
        request = v1.RenderRequest(session_id=session,
                                   parameters=v1.RenderParameters(**parameters))
        return self._render(request, timeout, as_array, reply)

    def render_store(self, path, timeout=120, as_array=False, reply=False, **parameters):
        """The same for the OME-Zarr store at `path` on the daemon's host (absolute, beneath its
        export roots: a `microvol batch` reconstruction, an export), which the daemon reads at
        the finest pyramid level its volume memory budget has room for (the reply's
        volume_level)."""
        request = v1.RenderRequest(store_path=path, parameters=v1.RenderParameters(**parameters))
        return self._render(request, timeout, as_array, reply)

    def _render(self, request, timeout, as_array, reply):
        response = self._call("Render", request, timeout=timeout)
        if reply:
            return response
        return _decode(response.png) if as_array else response.png

    def export(self, session, path, format="ome-tiff", timeout=600, allow_large=False,
               **mesh):
        """Writes the session's newest volume to `path` on this machine (OME-TIFF, or a PLY/STL
        mesh: `mesh` holds MeshParameters fields: source, level, inside, label, decimate; a mesh
        estimated over the daemon's mesh_max_mbytes is refused unless `allow_large`). The file
        appears complete or not at all. Returns {"bytes", "volume_version", "volume_level"}
        (volume_level: the volume's resolution level, 0 full; see session()'s)."""
        request = v1.ExportRequest(session_id=session, format=format, allow_large=allow_large,
                                   mesh=v1.MeshParameters(**mesh))
        directory = os.path.dirname(os.path.abspath(path))
        fd, temp = tempfile.mkstemp(dir=directory, prefix=".microvol-export-")
        received = total = version = level = 0
        try:
            with os.fdopen(fd, "wb") as out:
                for chunk in self._stub.Export(request, metadata=self._metadata,
                                               timeout=timeout):
                    if chunk.stage:
                        continue  # the daemon's progress while it makes a mesh
                    out.write(chunk.data)
                    received += len(chunk.data)
                    total, version = chunk.total_bytes, chunk.volume_version
                    level = chunk.volume_level
                out.flush()
                os.fsync(out.fileno())
            if received != total:
                raise IOError(f"{path}: received {received} of {total} bytes")
            os.replace(temp, path)
        except BaseException:
            if os.path.exists(temp):
                os.unlink(temp)
            raise
        return {"bytes": received, "volume_version": version, "volume_level": level}

    def volume_array(self, session, timeout=600):
        """The session's newest volume as a numpy array from its OME-TIFF: (z, y, x) for density
        alone, (c, z, y, x) with more channels — density first, then the sections' colours,
        nuclei and zones where the volume has them."""
        import numpy
        import tifffile  # only where arrays are asked for

        with tempfile.TemporaryDirectory(prefix="microvol-volume-") as directory:
            path = os.path.join(directory, "volume.ome.tif")
            self.export(session, path, timeout=timeout)
            with tifffile.TiffFile(path) as tiff:
                series = tiff.series[0]
                array = series.asarray()
                # The file is written a section at a time (z outer, c inner): channels first here.
                if "C" in series.axes:
                    array = numpy.moveaxis(array, series.axes.index("C"), 0)
                return array

    def export_zarr(self, session, path, live=False, until_slices=0, chunk=0):
        """Has microvold write an OME-Zarr store at `path` (absolute, on the daemon's host);
        yields a progress dict per update (slices, volume_version, rewritten, append_ms,
        volume_level)."""
        request = v1.ExportZarrRequest(session_id=session, path=path, live=live,
                                       until_slices=until_slices, chunk=chunk)
        for progress in self._stub.ExportZarr(request, metadata=self._metadata):
            yield to_python(progress)

    def watch(self, session=0, timeout=None):
        """Yields the daemon's events (dicts with serial, kind, session_id, ...) as they happen;
        the first is "watching". Stop iterating (or close the client) to end it."""
        for event in self._stub.WatchEvents(v1.WatchEventsRequest(session_id=session),
                                            metadata=self._metadata, timeout=timeout):
            yield to_python(event)
