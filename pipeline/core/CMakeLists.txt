# microvol_core: errors, frames, pixel formats, slice metadata, logging, bounded queue.
# Depends on neither OpenCV nor gRPC (DESIGN.md).
add_library(microvol_core STATIC
    error.cpp
    frame.cpp
    json_nesting.cpp
    logging.cpp
    memory_budget.cpp
    pixel_format.cpp
    slice_metadata.cpp
)
microvol_headers(microvol_core PUBLIC pipeline/core)
target_link_libraries(microvol_core
    PUBLIC
        tl::expected
        fmt::fmt
        spdlog::spdlog
        Threads::Threads
)
microvol_set_warnings(microvol_core)
