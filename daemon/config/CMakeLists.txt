find_package(yaml-cpp CONFIG REQUIRED)
add_library(microvol_config STATIC daemon_config.cpp)
target_link_libraries(microvol_config PUBLIC microvol_core PRIVATE yaml-cpp)
microvol_set_warnings(microvol_config)
