cmake_minimum_required(VERSION 3.25)
project(microvol VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
    set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(MICROVOL_WERROR "Treat compiler warnings as errors" ON)
option(MICROVOL_BUILD_TESTS "Build the test suites" ON)
option(MICROVOL_BUILD_BENCH "Build the benchmarks" ON)
# The fuzz build (scripts/fuzz.sh): Clang, sanitizers and libFuzzer on every library, and only
# the libraries the fuzz targets need plus the targets themselves (fuzz/).
option(MICROVOL_FUZZ "Build the libFuzzer targets instead of the service" OFF)

list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
include(MicrovolWarnings)
include(MicrovolTest)
include(MicrovolHeaders)

if(MICROVOL_FUZZ)
    if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
        message(FATAL_ERROR "MICROVOL_FUZZ needs Clang (CXX=clang++): libFuzzer is Clang's")
    endif()
    add_compile_options(-fsanitize=fuzzer-no-link,address,undefined
                        -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g)
    add_link_options(-fsanitize=address,undefined)
endif()

# Every dependency is a Debian 12 package (scripts/setup.sh); nothing is downloaded.
find_package(tl-expected CONFIG REQUIRED)
find_package(fmt CONFIG REQUIRED)
find_package(spdlog CONFIG REQUIRED)
find_package(nlohmann_json CONFIG REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc video imgcodecs)
find_package(OpenImageIO CONFIG REQUIRED)
find_package(TBB CONFIG REQUIRED)
find_package(pugixml CONFIG REQUIRED)
find_package(glm CONFIG REQUIRED)
find_package(Threads REQUIRED)

# The version, configured into microvol/version.h (microvol_version: its include directory).
configure_file(cmake/version.h.in ${CMAKE_CURRENT_BINARY_DIR}/generated/microvol/version.h @ONLY)
add_library(microvol_version INTERFACE)
target_include_directories(microvol_version INTERFACE ${CMAKE_CURRENT_BINARY_DIR}/generated)

add_subdirectory(proto)
add_subdirectory(pipeline)
add_subdirectory(drivers)
if(MICROVOL_FUZZ)
    add_subdirectory(daemon/config)
    add_subdirectory(daemon/parameters)
    add_subdirectory(daemon/api)
    add_subdirectory(daemon/volume_parameters)
    enable_testing()
    add_subdirectory(fuzz)
    return()
endif()
add_subdirectory(daemon)
add_subdirectory(clients/python)

# `cmake --install build`: the two programs, the configuration (every key with its default), the
# udev rules for USB3 Vision cameras and the hardened systemd unit, which names the installed paths — so the prefix is chosen when
# configuring (-DCMAKE_INSTALL_PREFIX=/usr puts the configuration in /etc), not at install time.
include(GNUInstallDirs)
install(TARGETS microvold microvol RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(FILES config/microvold.yaml DESTINATION ${CMAKE_INSTALL_SYSCONFDIR}/microvol)
configure_file(config/systemd/microvold.service.in microvold.service @ONLY)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/microvold.service
        DESTINATION lib/systemd/system)
install(FILES config/systemd/microvol.sysusers DESTINATION lib/sysusers.d RENAME microvol.conf)
# udev reads /usr/local/lib/udev/rules.d as well as /usr/lib/udev/rules.d.
install(FILES config/udev/70-microvol.rules DESTINATION lib/udev/rules.d)

if(MICROVOL_BUILD_TESTS)
    enable_testing()
    find_package(GTest CONFIG REQUIRED)
    add_subdirectory(tests)
endif()

if(MICROVOL_BUILD_BENCH)
    find_package(benchmark CONFIG REQUIRED)
    add_subdirectory(bench)
endif()
