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
    benchmark::benchmark
)
microvol_set_warnings(microvol_bench_render)
