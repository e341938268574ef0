add_subdirectory(core)

# microvol_pipeline: image I/O and the 2D slice stages (registration, volume and rendering join
# it in later issues). Depends on microvol_core, OpenCV, OpenImageIO; never on gRPC.
add_library(microvol_pipeline STATIC
    io/file_list.cpp
    io/image.cpp
    io/image_file.cpp
    register/register.cpp
    register/transform.cpp
    register/warp.cpp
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
target_link_libraries(microvol_pipeline
    PUBLIC
        microvol_core
        opencv_core
        opencv_imgproc
        opencv_video
    PRIVATE
        OpenImageIO::OpenImageIO
        nlohmann_json::nlohmann_json
)
microvol_set_warnings(microvol_pipeline)
