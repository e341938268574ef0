# microvol_drivers: the camera interface, the explicit driver table and the backends. The replay
# backend (and the GigE replay server) read image files with the pipeline's reader: of the
# pipeline, drivers link microvol_io alone.
add_library(microvol_drivers STATIC
    camera.cpp
    registry.cpp
    replay/replay_driver.cpp
    replay/replay_hints.cpp
)
target_link_libraries(microvol_drivers
    PUBLIC
        microvol_core
    PRIVATE
        microvol_io
        nlohmann_json::nlohmann_json
)
microvol_headers(microvol_drivers PUBLIC drivers)
microvol_set_warnings(microvol_drivers)

# Optional backends: AUTO builds one when its library is installed, ON requires it, OFF skips it.
# optional_driver(NAME PKG_MODULE APT_PACKAGES SOURCES...) adds MICROVOL_DRIVER_<NAME> (the
# option), MICROVOL_HAVE_<NAME> (the compile definition and, in the parent scope, whether it was
# built) and appends the driver to built_drivers.
set(built_drivers replay)
function(optional_driver name module apt_packages)
    string(TOUPPER "${name}" upper)
    set(MICROVOL_DRIVER_${upper} AUTO CACHE STRING "${name} camera driver: AUTO, ON or OFF")
    set(found FALSE)
    if(NOT MICROVOL_DRIVER_${upper} STREQUAL "OFF")
        find_package(PkgConfig)
        if(PkgConfig_FOUND)
            pkg_check_modules(${upper}_PKG IMPORTED_TARGET ${module})
        endif()
        if(${upper}_PKG_FOUND)
            target_sources(microvol_drivers PRIVATE ${ARGN})
            target_link_libraries(microvol_drivers PRIVATE PkgConfig::${upper}_PKG)
            # Public: the CLI and tests offer what depends on a backend only when it is built.
            target_compile_definitions(microvol_drivers PUBLIC MICROVOL_HAVE_${upper}=1)
            set(found TRUE)
            set(built_drivers ${built_drivers} ${name} PARENT_SCOPE)
        elseif(MICROVOL_DRIVER_${upper} STREQUAL "ON")
            message(FATAL_ERROR "MICROVOL_DRIVER_${upper}=ON but ${module} was not found "
                                "(apt-get install ${apt_packages})")
        endif()
    endif()
    set(MICROVOL_HAVE_${upper} ${found} PARENT_SCOPE)
endfunction()

# GenICam (GigE Vision, USB3 Vision); Aravis' pkg-config file needs libusb's.
optional_driver(aravis aravis-0.8 "libaravis-dev libusb-1.0-0-dev"
    aravis/aravis_driver.cpp aravis/gige_replay_server.cpp)
# V4L2: the kernel headers and libv4lconvert (unpacks and decodes YUYV, MJPEG, ...).
optional_driver(v4l2 libv4lconvert libv4l-dev
    v4l2/v4l2_device.cpp v4l2/v4l2_driver.cpp v4l2/ycbcr.cpp v4l2/ycbcr_decoder.cpp)
# libcamera (Debian 12: 0.0.3).
optional_driver(libcamera libcamera libcamera-dev libcamera/libcamera_driver.cpp)
# For the tests: which backends (and their extra tests) exist.
set(MICROVOL_HAVE_ARAVIS ${MICROVOL_HAVE_ARAVIS} PARENT_SCOPE)
set(MICROVOL_HAVE_V4L2 ${MICROVOL_HAVE_V4L2} PARENT_SCOPE)
set(MICROVOL_HAVE_LIBCAMERA ${MICROVOL_HAVE_LIBCAMERA} PARENT_SCOPE)

list(JOIN built_drivers ", " built_drivers_text)
message(STATUS "microvol camera drivers: ${built_drivers_text}")
