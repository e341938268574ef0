add_library(microvol_app STATIC app.cpp data_dir_lock.cpp service_manager.cpp)
target_link_libraries(microvol_app PUBLIC microvol_rpc microvol_store PRIVATE microvol_web microvol_config microvol_version CLI11::CLI11
    nlohmann_json::nlohmann_json)
microvol_headers(microvol_app PUBLIC daemon/app)
microvol_set_warnings(microvol_app)
