add_subdirectory(core)

# The pipeline as seven libraries, each reaching only the headers of what it links (DESIGN.md's
# layers; microvol_headers enforces them). Headers depend on:
#
#   io       -> core
#   stages   -> core                (sources also io)
#   register -> core                (sources also io)
#   volume   -> register, core      (sources also io)
#   build    -> volume, stages, register, core
#   render   -> volume
#   export   -> volume              (sources also io)
#
# None depends on gRPC. Public: what a library's headers include; private: what only its
# sources use.

# Blosc (OME-Zarr chunks) ships only a pkg-config file in Debian.
find_package(PkgConfig REQUIRED)
pkg_check_modules(BLOSC REQUIRED IMPORTED_TARGET blosc)
# OpenSlide reads slide scanners' whole-slide images (io/whole_slide.h).
pkg_check_modules(OPENSLIDE REQUIRED IMPORTED_TARGET openslide)
# libtiff reads TIFF directories to check that a file is complete (io/image_integrity.h).
find_package(TIFF REQUIRED)

# microvol_io: image files and uploads (OpenImageIO), whole slides, atomic files, file lists.
add_library(microvol_io STATIC
    io/atomic_file.cpp
    io/file_list.cpp
    io/image.cpp
    io/image_file.cpp
    io/image_integrity.cpp
    io/section_file.cpp
    io/whole_slide.cpp
)
microvol_headers(microvol_io PUBLIC pipeline/io)
target_link_libraries(microvol_io
    PUBLIC microvol_core opencv_core
    PRIVATE
        OpenImageIO::OpenImageIO
        PkgConfig::OPENSLIDE
        TIFF::TIFF
        TBB::tbb
        opencv_imgcodecs
        opencv_imgproc
)

# microvol_stages: the paper's 2D chain — median, contrast, stain, zones, nuclei, merge.
add_library(microvol_stages STATIC
    stages/contrast.cpp
    stages/lookup.cpp
    stages/median.cpp
    stages/merge.cpp
    stages/segment.cpp
    stages/slice_chain.cpp
    stages/stain.cpp
    stages/zones.cpp
    stages/zones_geojson.cpp
)
microvol_headers(microvol_stages PUBLIC pipeline/stages)
target_link_libraries(microvol_stages
    PUBLIC microvol_core opencv_core
    PRIVATE microvol_io nlohmann_json::nlohmann_json opencv_imgproc
)

# microvol_register: transforms, automatic and elastic registration, series and stack solves.
add_library(microvol_register STATIC
    register/displacement_field.cpp
    register/elastic.cpp
    register/register.cpp
    register/series_registrar.cpp
    register/stack_alignment.cpp
    register/tissue_signal.cpp
    register/transform.cpp
    register/warp.cpp
)
microvol_headers(microvol_register PUBLIC pipeline/register)
target_link_libraries(microvol_register
    PUBLIC microvol_core opencv_core
    PRIVATE microvol_io nlohmann_json::nlohmann_json opencv_imgproc opencv_video
)

# microvol_volume: slices stacked into an anisotropic volume.
add_library(microvol_volume STATIC
    volume/label_colours.cpp
    volume/slice_spill.cpp
    volume/slice_stack.cpp
    volume/volume.cpp
)
microvol_headers(microvol_volume PUBLIC pipeline/volume)
target_link_libraries(microvol_volume
    PUBLIC microvol_core microvol_register opencv_core
    PRIVATE microvol_io opencv_imgproc
)

# microvol_build: the one builder of a volume from a series (the offline build and the live
# volume): registration, the series' zones, placement on the first slice's canvas.
add_library(microvol_build STATIC build/series_builder.cpp)
microvol_headers(microvol_build PUBLIC pipeline/build)
target_link_libraries(microvol_build
    PUBLIC microvol_core microvol_register microvol_stages microvol_volume opencv_core
)

# microvol_render: the ray caster, its classifiers and camera.
add_library(microvol_render STATIC
    render/camera.cpp
    render/classifier.cpp
    render/classifier_json.cpp
    render/empty_space.cpp
    render/fitted_classifier.cpp
    render/renderer.cpp
)
microvol_headers(microvol_render PUBLIC pipeline/render)
target_link_libraries(microvol_render
    PUBLIC microvol_core microvol_volume opencv_core glm::glm
    PRIVATE TBB::tbb nlohmann_json::nlohmann_json opencv_imgproc
)
# The ray caster's per-lane square roots vectorise only when they need not set errno (their
# arguments are never negative); its 8-lane vectors never cross an ABI boundary (all inline,
# internal), so GCC's note that their calling convention differs with AVX does not apply.
set_source_files_properties(render/renderer.cpp PROPERTIES COMPILE_OPTIONS
    "-fno-math-errno;-Wno-psabi")

# microvol_export: volumes to OME-TIFF, OME-Zarr (and back) and meshes.
add_library(microvol_export STATIC
    export/export_format.cpp
    export/mesh.cpp
    export/ome_tiff.cpp
    export/ome_zarr.cpp
    export/ome_zarr_reader.cpp
)
microvol_headers(microvol_export PUBLIC pipeline/export)
target_link_libraries(microvol_export
    PUBLIC microvol_core microvol_volume opencv_core
    PRIVATE
        microvol_io
        microvol_version
        PkgConfig::BLOSC
        OpenImageIO::OpenImageIO
        TBB::tbb
        nlohmann_json::nlohmann_json
        opencv_imgproc
        pugixml::pugixml
)

foreach(library io stages register volume build render export)
    microvol_set_warnings(microvol_${library})
endforeach()
