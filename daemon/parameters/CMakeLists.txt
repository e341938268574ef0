# microvol_parameters: the parameter families' common description (parameter_field.h) and the
# session's processing record with its table — what the store keeps, the daemon runs and the
# online CLI edits, without SQLite, gRPC or the image pipeline's code.
add_library(microvol_parameters STATIC camera_settings.cpp processing_json.cpp
                                       processing_parameters.cpp processing_pipeline.cpp)
target_link_libraries(microvol_parameters
    PUBLIC microvol_core microvol_register microvol_stages
    PRIVATE nlohmann_json::nlohmann_json
)
microvol_headers(microvol_parameters PUBLIC daemon/parameters)
microvol_set_warnings(microvol_parameters)
