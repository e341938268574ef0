# microvol_set_warnings(TARGET) — the project's warning set, applied per target (never directory-wide).
function(microvol_set_warnings target)
    target_compile_options(${target} PRIVATE
        -Wall
        -Wextra
        -Wpedantic
        -Wshadow
        -Wnon-virtual-dtor
        -Wconversion
        -Wno-sign-conversion
        # g++ 12 reports false -Wrestrict positives inside std::string's operator+ at -O2
        # (GCC bug 105329); the warning stays off until the toolchain is fixed.
        -Wno-restrict
        $<$<BOOL:${MICROVOL_WERROR}>:-Werror>
    )
endfunction()
