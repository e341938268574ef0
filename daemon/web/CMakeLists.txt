# microvol_web: the browser interface — the page (static/, embedded at build time) and the
# HTTP/JSON gateway to the gRPC service (cpp-httplib).
find_package(PkgConfig REQUIRED)
pkg_check_modules(CPP_HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
find_package(OpenSSL REQUIRED)

set(MICROVOL_WEB_FILES index.html app.js app.css)
list(TRANSFORM MICROVOL_WEB_FILES PREPEND "${CMAKE_CURRENT_SOURCE_DIR}/static/" OUTPUT_VARIABLE web_sources)
add_custom_command(
    OUTPUT "${CMAKE_CURRENT_BINARY_DIR}/web_assets.cpp"
    COMMAND "${CMAKE_COMMAND}" "-DOUTPUT=${CMAKE_CURRENT_BINARY_DIR}/web_assets.cpp"
            "-DBASE=${CMAKE_CURRENT_SOURCE_DIR}/static" "-DFILES=${MICROVOL_WEB_FILES}"
            -P "${PROJECT_SOURCE_DIR}/cmake/embed_files.cmake"
    DEPENDS ${web_sources} "${PROJECT_SOURCE_DIR}/cmake/embed_files.cmake"
    COMMENT "Embedding the browser interface"
    VERBATIM)

add_library(microvol_web STATIC grpc_transcoder.cpp web_gateway.cpp zarr_files.cpp
    "${CMAKE_CURRENT_BINARY_DIR}/web_assets.cpp")
target_link_libraries(microvol_web
    PUBLIC microvol_config microvol_proto microvol_rpc
    PRIVATE PkgConfig::CPP_HTTPLIB microvol_io OpenSSL::Crypto nlohmann_json::nlohmann_json)
microvol_headers(microvol_web PUBLIC daemon/web)
microvol_set_warnings(microvol_web)
