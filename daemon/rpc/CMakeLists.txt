# microvol_rpc: the gRPC adapter (the only code that includes gRPC headers besides the CLI's
# client calls).
find_package(OpenSSL REQUIRED)  # constant-time comparison of token hashes
add_library(microvol_rpc STATIC
    calls_in_flight.cpp
    camera_preview.cpp
    convert.cpp
    microvol_service.cpp
    newest_volume.cpp
    export_parameters.cpp
    remote_access.cpp
    render_parameters.cpp
    slice_rpcs.cpp
    status.cpp
    unix_listener.cpp
    volume_rpcs.cpp
    watch_events.cpp
    zarr_export.cpp
)
target_link_libraries(microvol_rpc
    PUBLIC
        microvol_api
        microvol_config
        microvol_export
        microvol_proto
        microvol_render
        microvol_session
        microvol_store
        microvol_volume_parameters
    PRIVATE
        microvol_drivers
        microvol_io
        microvol_register
        microvol_stages
        microvol_version
        opencv_imgcodecs
        opencv_imgproc
        yaml-cpp
        OpenSSL::Crypto
)
microvol_headers(microvol_rpc PUBLIC daemon/rpc)
microvol_set_warnings(microvol_rpc)
