# microvol_proto: C++ code generated from proto/microvol/v1/*.proto (protoc + grpc_cpp_plugin).
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)

set(proto_file "${CMAKE_CURRENT_SOURCE_DIR}/microvol/v1/microvol.proto")
set(generated_dir "${CMAKE_CURRENT_BINARY_DIR}/generated")
set(generated
    "${generated_dir}/microvol/v1/microvol.pb.cc"
    "${generated_dir}/microvol/v1/microvol.pb.h"
    "${generated_dir}/microvol/v1/microvol.grpc.pb.cc"
    "${generated_dir}/microvol/v1/microvol.grpc.pb.h"
)
add_custom_command(
    OUTPUT ${generated}
    COMMAND ${CMAKE_COMMAND} -E make_directory "${generated_dir}"
    COMMAND protobuf::protoc
        --proto_path=${CMAKE_CURRENT_SOURCE_DIR}
        --cpp_out=${generated_dir}
        --grpc_out=${generated_dir}
        --plugin=protoc-gen-grpc=$<TARGET_FILE:gRPC::grpc_cpp_plugin>
        ${proto_file}
    DEPENDS ${proto_file}
    COMMENT "Generating C++ from microvol/v1/microvol.proto"
)
add_library(microvol_proto STATIC ${generated})
target_include_directories(microvol_proto SYSTEM PUBLIC "${generated_dir}")
target_link_libraries(microvol_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)
