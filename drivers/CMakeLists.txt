# microvol_drivers: the camera interface, the explicit driver table and the backends. The replay
# backend reads image files with the pipeline's reader (pipeline/io), hence microvol_pipeline.
add_library(microvol_drivers STATIC
    camera.cpp
    registry.cpp
    replay/replay_driver.cpp
)
target_link_libraries(microvol_drivers
    PUBLIC
        microvol_core
    PRIVATE
        microvol_pipeline
        nlohmann_json::nlohmann_json
)
microvol_set_warnings(microvol_drivers)
