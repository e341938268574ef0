# microvol_gtest(<target> LABEL <label> SOURCES <file>...
#                [LIBRARIES <library>...] [DEFINITIONS <NAME=value>...] [STARTS <target>...]
#                [LOCK <resource>] [NO_DISCOVER])
#
# A GoogleTest executable: linked privately with LIBRARIES and gtest_main, the project's include
# root and warnings, and its tests discovered into CTest under LABEL. STARTS names the programs
# its tests run (built before it; their paths reach the test through DEFINITIONS). LOCK: a
# resource its tests hold one at a time (a port, the machine's cores). NO_DISCOVER: the caller
# registers the tests itself (with filters, say).
include(GoogleTest)

function(microvol_gtest target)
    cmake_parse_arguments(PARSE_ARGV 1 arg "NO_DISCOVER" "LABEL;LOCK"
        "SOURCES;LIBRARIES;DEFINITIONS;STARTS")
    if(NOT arg_LABEL OR NOT arg_SOURCES)
        message(FATAL_ERROR "microvol_gtest(${target}): LABEL and SOURCES are required")
    endif()
    add_executable(${target} ${arg_SOURCES})
    target_link_libraries(${target} PRIVATE ${arg_LIBRARIES} GTest::gtest_main)
    target_include_directories(${target} PRIVATE "${PROJECT_SOURCE_DIR}")
    if(arg_DEFINITIONS)
        target_compile_definitions(${target} PRIVATE ${arg_DEFINITIONS})
    endif()
    if(arg_STARTS)
        add_dependencies(${target} ${arg_STARTS})
    endif()
    microvol_set_warnings(${target})
    if(NOT arg_NO_DISCOVER)
        set(lock)
        if(arg_LOCK)
            set(lock RESOURCE_LOCK ${arg_LOCK})
        endif()
        gtest_discover_tests(${target} PROPERTIES LABELS ${arg_LABEL} ${lock})
    endif()
endfunction()
