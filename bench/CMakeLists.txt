# Google Benchmark suites; bench/run.sh runs them next to the peer comparisons in bench/peers/.
add_executable(microvol_bench_stages stages_bench.cpp)
target_link_libraries(microvol_bench_stages PRIVATE
    microvol_test_support
    benchmark::benchmark
    TBB::tbb
)
microvol_set_warnings(microvol_bench_stages)

add_executable(microvol_bench_registration registration_bench.cpp)
target_link_libraries(microvol_bench_registration PRIVATE
    microvol_test_support
    benchmark::benchmark
)
microvol_set_warnings(microvol_bench_registration)

add_executable(microvol_bench_render render_bench.cpp)
target_link_libraries(microvol_bench_render PRIVATE
    microvol_test_support
    microvol_export
    benchmark::benchmark
)
microvol_set_warnings(microvol_bench_render)

# The daemon end to end (starts the real microvold; see daemon_bench.cpp).
add_executable(microvol_bench_daemon daemon_bench.cpp)
find_package(SQLite3 REQUIRED)
target_link_libraries(microvol_bench_daemon PRIVATE
    microvol_proto
    microvol_test_support  # BM_RestartDeep's synthetic sections
    opencv_imgcodecs
    benchmark::benchmark
    SQLite::SQLite3  # BM_Restart/reuse:0 deletes the stored registrations
)
target_include_directories(microvol_bench_daemon PRIVATE "${PROJECT_SOURCE_DIR}")
target_compile_definitions(microvol_bench_daemon PRIVATE
    MICROVOLD="$<TARGET_FILE:microvold>"
    MICROVOL_SAMPLE_SERIES="${PROJECT_SOURCE_DIR}/tests/data/deepslice-glta/sections-50pc")
add_dependencies(microvol_bench_daemon microvold)
microvol_set_warnings(microvol_bench_daemon)

add_executable(microvol_bench_export export_bench.cpp)
target_link_libraries(microvol_bench_export PRIVATE
    microvol_test_support
    benchmark::benchmark
)
microvol_set_warnings(microvol_bench_export)

# The live volume's cost per new slice at depth (the daemon's LiveStack; see live_volume_bench.cpp).
add_executable(microvol_bench_live live_volume_bench.cpp)
target_link_libraries(microvol_bench_live PRIVATE
    microvol_session
    microvol_test_support
    benchmark::benchmark
)
microvol_set_warnings(microvol_bench_live)

# Batch reconstruction against the single-process build, here and on a one-node Slurm the
# benchmark starts (batch_bench.cpp; root).
add_executable(microvol_bench_batch batch_bench.cpp)
target_link_libraries(microvol_bench_batch PRIVATE
    microvol_test_support
    nlohmann_json::nlohmann_json
    benchmark::benchmark
)
target_include_directories(microvol_bench_batch PRIVATE "${PROJECT_SOURCE_DIR}")
target_compile_definitions(microvol_bench_batch PRIVATE MICROVOL_CLI="$<TARGET_FILE:microvol>")
add_dependencies(microvol_bench_batch microvol)
microvol_set_warnings(microvol_bench_batch)
