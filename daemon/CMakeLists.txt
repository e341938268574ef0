add_subdirectory(config)
add_subdirectory(store)
add_subdirectory(rpc)
add_subdirectory(app)
add_subdirectory(cli)

add_executable(microvold main.cpp)
target_link_libraries(microvold PRIVATE microvol_app)
microvol_set_warnings(microvold)
