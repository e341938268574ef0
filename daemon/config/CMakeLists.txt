find_package(yaml-cpp CONFIG REQUIRED)
find_package(OpenSSL REQUIRED)  # SHA-256 and random bytes for remote access tokens
add_library(microvol_config STATIC daemon_config.cpp path_roots.cpp token_file.cpp token_hash.cpp)
target_link_libraries(microvol_config PUBLIC microvol_core PRIVATE yaml-cpp OpenSSL::Crypto fmt::fmt)
microvol_headers(microvol_config PUBLIC daemon/config)
microvol_set_warnings(microvol_config)
