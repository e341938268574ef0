# microvol_api: the API's parameter messages read and written by the parameter tables
# (parameter_table.h, through protobuf reflection), shared by the daemon (reading requests) and
# the online CLI (writing them): the generated messages and protobuf, no pipeline.
add_library(microvol_api STATIC message_fields.cpp session_messages.cpp)
target_link_libraries(microvol_api PUBLIC microvol_parameters microvol_proto)
microvol_headers(microvol_api PUBLIC daemon/api)
microvol_set_warnings(microvol_api)
