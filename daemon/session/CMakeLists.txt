# microvol_session: what the daemon runs per session — cameras, the processing queue and live
# volume, the event bus — and the work pool its RPC handlers hand blocking work to.
find_package(PkgConfig REQUIRED)
pkg_check_modules(XXHASH REQUIRED IMPORTED_TARGET libxxhash)  # the placed planes' checksum
add_library(microvol_session STATIC
    event_bus.cpp
    live_sessions.cpp
    session_capture.cpp
    session_cameras.cpp
    session_editor.cpp
    slice_views.cpp
    stored_slices.cpp
    live_stack.cpp
    plane_cache.cpp
    session_processor.cpp
    store_volumes.cpp
    volume_memory.cpp
    work_pool.cpp
    zone_labels.cpp
)
target_link_libraries(microvol_session
    PUBLIC
        microvol_build
        microvol_config
        microvol_core
        microvol_drivers
        microvol_register
        microvol_render
        microvol_stages
        microvol_store
        microvol_volume
    PRIVATE microvol_export microvol_io microvol_version PkgConfig::XXHASH
)
microvol_headers(microvol_session PUBLIC daemon/session)
microvol_set_warnings(microvol_session)
