# microvol_rpc: the gRPC adapter (the only code that includes gRPC headers besides the CLI's
# client calls).
add_library(microvol_rpc STATIC
    convert.cpp
    microvol_service.cpp
    newest_volume.cpp
    export_parameters.cpp
    render_parameters.cpp
    slice_rpcs.cpp
    status.cpp
    volume_rpcs.cpp
    watch_events.cpp
    zarr_export.cpp
)
target_link_libraries(microvol_rpc
    PUBLIC microvol_proto microvol_store microvol_session
    PRIVATE microvol_drivers microvol_pipeline opencv_imgcodecs
)
microvol_set_warnings(microvol_rpc)
