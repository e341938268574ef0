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

list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
include(MicrovolWarnings)

# Every dependency is a Debian 12 package (scripts/setup.sh); nothing is downloaded.
find_package(tl-expected CONFIG REQUIRED)
find_package(fmt CONFIG REQUIRED)
find_package(spdlog CONFIG REQUIRED)
find_package(nlohmann_json CONFIG REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc video)
find_package(OpenImageIO CONFIG REQUIRED)
find_package(TBB CONFIG REQUIRED)
find_package(pugixml CONFIG REQUIRED)
find_package(glm CONFIG REQUIRED)
find_package(Threads REQUIRED)

add_subdirectory(pipeline)
add_subdirectory(daemon)

if(MICROVOL_BUILD_TESTS)
    enable_testing()
    find_package(GTest CONFIG REQUIRED)
    add_subdirectory(tests)
endif()

if(MICROVOL_BUILD_BENCH)
    find_package(benchmark CONFIG REQUIRED)
    add_subdirectory(bench)
endif()
