# microvol_store: the daemon's SQLite catalog and slice files.
find_package(SQLite3 REQUIRED)
add_library(microvol_store STATIC catalog.cpp export_journal.cpp slice_store.cpp)
target_link_libraries(microvol_store
    PUBLIC microvol_core microvol_parameters microvol_register
    PRIVATE microvol_io microvol_stages SQLite::SQLite3 nlohmann_json::nlohmann_json
)
microvol_headers(microvol_store PUBLIC daemon/store)
microvol_set_warnings(microvol_store)
