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

# Optional backends: AUTO builds one when its library is installed, ON requires it, OFF skips it.
set(MICROVOL_DRIVER_ARAVIS AUTO CACHE STRING "Aravis (GenICam) camera driver: AUTO, ON or OFF")
set(built_drivers replay)
if(NOT MICROVOL_DRIVER_ARAVIS STREQUAL "OFF")
    find_package(PkgConfig)
    if(PkgConfig_FOUND)
        pkg_check_modules(ARAVIS IMPORTED_TARGET aravis-0.8)
    endif()
    if(ARAVIS_FOUND)
        target_sources(microvol_drivers PRIVATE aravis/aravis_driver.cpp)
        target_link_libraries(microvol_drivers PRIVATE PkgConfig::ARAVIS)
        target_compile_definitions(microvol_drivers PRIVATE MICROVOL_HAVE_ARAVIS=1)
        list(APPEND built_drivers aravis)
    elseif(MICROVOL_DRIVER_ARAVIS STREQUAL "ON")
        message(FATAL_ERROR "MICROVOL_DRIVER_ARAVIS=ON but aravis-0.8 was not found "
                            "(apt-get install libaravis-dev libusb-1.0-0-dev)")
    endif()
endif()
list(JOIN built_drivers ", " built_drivers_text)
message(STATUS "microvol camera drivers: ${built_drivers_text}")
