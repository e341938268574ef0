# microvol_api: the API's parameter messages <-> the pipeline's parameters, one table per family
# (parameter_table.h: render_fields.h, mesh_fields.h), shared by the daemon (reading requests)
# and the CLI (declaring its options, writing requests): the generated messages and protobuf
# reflection, no calls.
add_library(microvol_api STATIC message_fields.cpp mesh_fields.cpp render_fields.cpp)
target_link_libraries(microvol_api PUBLIC microvol_export microvol_proto microvol_render)
microvol_headers(microvol_api PUBLIC daemon/api)
microvol_set_warnings(microvol_api)
