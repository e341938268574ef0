# libFuzzer targets (MICROVOL_FUZZ=ON with Clang; scripts/fuzz.sh builds them in build-fuzz/):
# one per parser and decoder a client or a file can reach. Every library is compiled with
# AddressSanitizer and UndefinedBehaviorSanitizer and libFuzzer's coverage; the targets link
# libFuzzer's main. CTest (label fuzz) runs each for MICROVOL_FUZZ_SECONDS from its seeds
# (fuzz/seeds/<target>: files of this repository), growing a corpus in the build folder.
set(MICROVOL_FUZZ_SECONDS 30 CACHE STRING "Seconds each fuzz target runs under CTest")
# Suppressions (tests/lsan.supp) match function names: without a symbolizer a known leak in
# OpenImageIO would fail a run whenever the fuzzer reaches it (seen on a minimal Debian).
find_program(MICROVOL_LLVM_SYMBOLIZER NAMES llvm-symbolizer llvm-symbolizer-14 REQUIRED)

# Each pipeline parser's target links the one library that holds it.
set(fuzz_pipeline_targets geojson transform_json zone_table classifier_json image_decode)
set(geojson_library microvol_stages)
set(transform_json_library microvol_register)
set(zone_table_library microvol_stages)
set(classifier_json_library microvol_render)
set(image_decode_library microvol_io)
foreach(name IN LISTS fuzz_pipeline_targets)
    add_executable(${name}_fuzz ${name}_fuzz.cpp)
    target_link_libraries(${name}_fuzz PRIVATE ${${name}_library} opencv_core)
endforeach()
add_executable(replay_json_fuzz replay_json_fuzz.cpp)
target_link_libraries(replay_json_fuzz PRIVATE microvol_drivers nlohmann_json::nlohmann_json)
add_executable(config_yaml_fuzz config_yaml_fuzz.cpp)
target_link_libraries(config_yaml_fuzz PRIVATE microvol_config)
add_executable(token_file_fuzz token_file_fuzz.cpp)
target_link_libraries(token_file_fuzz PRIVATE microvol_config)
# The handlers' request conversion, compiled here: the RPC library itself needs the server.
add_executable(rpc_request_fuzz rpc_request_fuzz.cpp
    ${PROJECT_SOURCE_DIR}/daemon/rpc/render_parameters.cpp
    ${PROJECT_SOURCE_DIR}/daemon/rpc/export_parameters.cpp)
target_link_libraries(rpc_request_fuzz PRIVATE microvol_api microvol_volume_parameters)

set(fuzz_targets ${fuzz_pipeline_targets} replay_json config_yaml token_file rpc_request)
foreach(name IN LISTS fuzz_targets)
    target_include_directories(${name}_fuzz PRIVATE "${PROJECT_SOURCE_DIR}")
    target_link_options(${name}_fuzz PRIVATE -fsanitize=fuzzer)
    set(corpus "${CMAKE_CURRENT_BINARY_DIR}/corpus/${name}")
    file(MAKE_DIRECTORY "${corpus}" "${CMAKE_CURRENT_BINARY_DIR}/findings")
    # New inputs go to the build folder's corpus; the seeds are only read.
    add_test(NAME fuzz.${name}
        COMMAND ${name}_fuzz -max_total_time=${MICROVOL_FUZZ_SECONDS} -timeout=20
                -rss_limit_mb=4096 -print_final_stats=1
                -artifact_prefix=${CMAKE_CURRENT_BINARY_DIR}/findings/${name}-
                "${corpus}" "${CMAKE_CURRENT_SOURCE_DIR}/seeds/${name}")
    # The one known third-party leak (OpenImageIO's per-thread error text, tests/lsan.supp) is
    # suppressed; matching it needs full allocation stacks, which cost a tenfold slowdown, so
    # only the target that reaches OpenImageIO takes them.
    set(environment "LSAN_OPTIONS=suppressions=${PROJECT_SOURCE_DIR}/tests/lsan.supp"
                    "ASAN_SYMBOLIZER_PATH=${MICROVOL_LLVM_SYMBOLIZER}")
    if(name STREQUAL "image_decode")
        list(APPEND environment "ASAN_OPTIONS=fast_unwind_on_malloc=0")
    endif()
    set_tests_properties(fuzz.${name} PROPERTIES LABELS fuzz ENVIRONMENT "${environment}")
endforeach()
