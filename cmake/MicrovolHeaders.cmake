# microvol_headers(<target> <PUBLIC|PRIVATE> <folder>...)
#
# Makes the headers under each <folder> of the source tree (e.g. pipeline/io) reachable to
# <target> as "<folder>/name.h" — and, PUBLIC, to everything that links it — and nothing else of
# the tree. Each target gets an include root of its own in the build tree holding links to its
# folders only, so a library that includes a header of one it does not link fails to compile:
# the build enforces the layering that the link graph states. Test, benchmark and fuzz code is
# white-box and includes from the project root instead (microvol_gtest, microvol_test_support).
function(microvol_headers target scope)
    set(root "${PROJECT_BINARY_DIR}/include/${target}")
    foreach(folder IN LISTS ARGN)
        if(NOT IS_DIRECTORY "${PROJECT_SOURCE_DIR}/${folder}")
            message(FATAL_ERROR "microvol_headers(${target}): ${folder} is not a source folder")
        endif()
        get_filename_component(parent "${root}/${folder}" DIRECTORY)
        file(MAKE_DIRECTORY "${parent}")
        file(CREATE_LINK "${PROJECT_SOURCE_DIR}/${folder}" "${root}/${folder}" SYMBOLIC)
    endforeach()
    target_include_directories(${target} ${scope} "${root}")
endfunction()
