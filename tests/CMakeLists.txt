# Shared by tests and benchmarks: the synthetic-section generator and test-data locations.
add_library(microvol_test_support STATIC
    support/anhir.cpp
    tools/synthetic_section.cpp
    tools/synthetic_volume.cpp
)
# Tests and benchmarks are white-box: they include from the project root, whatever they link.
target_include_directories(microvol_test_support PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(microvol_test_support PUBLIC
    microvol_export microvol_io microvol_register microvol_render microvol_stages microvol_volume)
target_compile_definitions(microvol_test_support
    PUBLIC MICROVOL_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data")
microvol_set_warnings(microvol_test_support)

add_executable(microvol-synth-volume tools/volume_synth_main.cpp)
target_link_libraries(microvol-synth-volume PRIVATE microvol_test_support CLI11::CLI11)
microvol_set_warnings(microvol-synth-volume)

add_executable(microvol-synth tools/synth_main.cpp)
target_link_libraries(microvol-synth PRIVATE microvol_test_support CLI11::CLI11)
microvol_set_warnings(microvol-synth)

microvol_gtest(microvol_unit_tests LABEL unit
    SOURCES
        unit/bounded_queue_test.cpp
        unit/contrast_test.cpp
        unit/core_test.cpp
        unit/image_file_test.cpp
        unit/median_test.cpp
        unit/memory_budget_test.cpp
        unit/merge_test.cpp
        unit/segment_test.cpp
        unit/slice_chain_test.cpp
        unit/stain_test.cpp
        unit/zones_geojson_test.cpp
        unit/zones_test.cpp
    LIBRARIES microvol_test_support OpenImageIO::OpenImageIO)
if(MICROVOL_HAVE_V4L2)
    target_sources(microvol_unit_tests PRIVATE unit/ycbcr_test.cpp)
    # imgcodecs: OpenCV's JPEG codec, the independent side of the MJPG decoding check.
    target_link_libraries(microvol_unit_tests PRIVATE microvol_drivers opencv_imgcodecs)
endif()

# Whole-slide images through OpenSlide, on pyramids made by vips and by tifffile (a script).
microvol_gtest(microvol_whole_slide_tests LABEL unit
    SOURCES unit/whole_slide_test.cpp
    LIBRARIES microvol_test_support
    DEFINITIONS MICROVOL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# Ground truth: synthetic sections with known masks, and the real ihc.png checked against an
# independent brute-force implementation.
microvol_gtest(microvol_segmentation_tests LABEL unit
    SOURCES unit/ihc_segmentation_test.cpp unit/synthetic_segmentation_test.cpp
    LIBRARIES microvol_test_support)

# Registration: transform model, automatic registration on real sections and landmarks, and the
# series builder that registers, zones and places a series.
microvol_gtest(microvol_registration_tests LABEL unit
    SOURCES
        unit/elastic_test.cpp
        unit/registration_test.cpp
        unit/series_builder_test.cpp
        unit/series_registrar_test.cpp
        unit/stack_alignment_test.cpp
        unit/transform_test.cpp
        unit/warp_test.cpp
    LIBRARIES microvol_build microvol_test_support nlohmann_json::nlohmann_json)

# Volumes, OME-TIFF files and the renderer (analytic checks, then golden images).
microvol_gtest(microvol_volume_tests LABEL unit
    SOURCES
        unit/empty_space_test.cpp
        unit/fitted_classifier_test.cpp
        unit/mesh_test.cpp
        unit/ome_zarr_test.cpp
        unit/ome_zarr_reader_test.cpp
        unit/phong_test.cpp
        unit/render_test.cpp
        unit/slice_spill_test.cpp
        unit/volume_test.cpp
    LIBRARIES microvol_test_support nlohmann_json::nlohmann_json
    # The npm OME-Zarr reader the export test checks with (installed there by scripts/setup.sh).
    DEFINITIONS MICROVOL_NGFF_TOOL_DIR="${CMAKE_CURRENT_SOURCE_DIR}/tools/ngff")
# The Phong test drives the renderer's 8-lane vectors directly (inline, never across an ABI
# boundary), as pipeline/render/renderer.cpp does.
set_source_files_properties(unit/phong_test.cpp PROPERTIES COMPILE_OPTIONS "-Wno-psabi")

microvol_gtest(microvol_golden_tests LABEL golden
    SOURCES unit/golden_test.cpp
    # imgcodecs: the golden PNGs read with their alpha.
    LIBRARIES microvol_test_support opencv_imgcodecs
    DEFINITIONS
        MICROVOL_GOLDEN_DIR="${CMAKE_CURRENT_SOURCE_DIR}/golden"
        MICROVOL_BINARY_DIR="${CMAKE_CURRENT_BINARY_DIR}")

# Every camera driver through one parameterised suite.
# The Aravis cases each start a fake GigE Vision camera on 127.0.0.1's GVCP port: one at a time;
# the GigE cases through the daemon start the real microvold.
microvol_gtest(microvol_conformance_tests LABEL conformance LOCK gige-loopback
    SOURCES
        conformance/camera_conformance.cpp
        conformance/host_cameras_test.cpp
        support/lossy_gige_link.cpp
    LIBRARIES microvol_drivers microvol_proto microvol_test_support
    DEFINITIONS
        MICROVOLD="$<TARGET_FILE:microvold>"
        MICROVOL_SAMPLE_SERIES="${CMAKE_CURRENT_SOURCE_DIR}/data/deepslice-glta/sections-50pc"
    STARTS microvold)
if(MICROVOL_HAVE_ARAVIS)  # a second, independent reader of a GigE camera's settings
    find_package(PkgConfig REQUIRED)
    pkg_check_modules(TEST_ARAVIS REQUIRED IMPORTED_TARGET aravis-0.8)
    target_link_libraries(microvol_conformance_tests PRIVATE PkgConfig::TEST_ARAVIS)
endif()

# The V4L2 driver against a real kernel: the conformance suite linked statically (it runs as the
# only program of a busybox initramfs) and booted with Debian's kernel and vivid under qemu by
# kernel/run-in-vm.sh. Its own copies of the few core sources it needs, built with header-only
# fmt, because Debian ships fmt and spdlog as shared libraries only.
if(MICROVOL_HAVE_V4L2)
    find_package(PkgConfig REQUIRED)
    pkg_check_modules(V4LCONVERT_STATIC REQUIRED libv4lconvert)
    add_executable(microvol_v4l2_kernel_tests
        conformance/camera_conformance.cpp
        conformance/v4l2_kernel_test.cpp
        ${PROJECT_SOURCE_DIR}/drivers/camera.cpp
        ${PROJECT_SOURCE_DIR}/drivers/v4l2/v4l2_device.cpp
        ${PROJECT_SOURCE_DIR}/drivers/v4l2/v4l2_driver.cpp
        ${PROJECT_SOURCE_DIR}/drivers/v4l2/ycbcr.cpp
        ${PROJECT_SOURCE_DIR}/drivers/v4l2/ycbcr_decoder.cpp
        ${PROJECT_SOURCE_DIR}/pipeline/core/error.cpp
        ${PROJECT_SOURCE_DIR}/pipeline/core/frame.cpp
        ${PROJECT_SOURCE_DIR}/pipeline/core/pixel_format.cpp
    )
    target_include_directories(microvol_v4l2_kernel_tests PRIVATE "${PROJECT_SOURCE_DIR}")
    target_link_libraries(microvol_v4l2_kernel_tests PRIVATE
        fmt::fmt-header-only
        tl::expected
        GTest::gtest_main
        ${V4LCONVERT_STATIC_STATIC_LIBRARIES}
        -static
    )
    microvol_set_warnings(microvol_v4l2_kernel_tests)
    # Never sanitized: the sanitizer runtimes cannot be linked statically (the debug preset's
    # flags are taken back for this one program; a no-op in other builds).
    target_compile_options(microvol_v4l2_kernel_tests PRIVATE -fno-sanitize=all)
    target_link_options(microvol_v4l2_kernel_tests PRIVATE -fno-sanitize=all)
    find_program(QEMU_SYSTEM_X86_64 qemu-system-x86_64)
    add_test(NAME v4l2_kernel_vivid
        COMMAND "${CMAKE_CURRENT_SOURCE_DIR}/kernel/run-in-vm.sh"
                "$<TARGET_FILE:microvol_v4l2_kernel_tests>")
    # 77: the VM could not be built here (no qemu, no kernel package); the script says why.
    set_tests_properties(v4l2_kernel_vivid PROPERTIES LABELS kernel SKIP_RETURN_CODE 77
        TIMEOUT 600)
endif()

# The libcamera driver against a real kernel camera: vimc, built out of tree by run-in-vm.sh
# --vimc for the kernel the VM boots, with libcamera's vimc pipeline handler. Dynamically linked
# (Debian ships libcamera as a shared library only): the script copies the libraries it needs.
if(MICROVOL_HAVE_LIBCAMERA)
    find_package(PkgConfig REQUIRED)
    pkg_check_modules(LIBCAMERA_KERNEL REQUIRED IMPORTED_TARGET libcamera)
    add_executable(microvol_libcamera_kernel_tests
        conformance/camera_conformance.cpp
        conformance/libcamera_kernel_test.cpp
        ${PROJECT_SOURCE_DIR}/drivers/camera.cpp
        ${PROJECT_SOURCE_DIR}/drivers/libcamera/libcamera_driver.cpp
        ${PROJECT_SOURCE_DIR}/pipeline/core/error.cpp
        ${PROJECT_SOURCE_DIR}/pipeline/core/frame.cpp
        ${PROJECT_SOURCE_DIR}/pipeline/core/pixel_format.cpp
    )
    target_include_directories(microvol_libcamera_kernel_tests PRIVATE "${PROJECT_SOURCE_DIR}")
    target_link_libraries(microvol_libcamera_kernel_tests PRIVATE
        fmt::fmt-header-only tl::expected GTest::gtest_main PkgConfig::LIBCAMERA_KERNEL)
    microvol_set_warnings(microvol_libcamera_kernel_tests)
    add_test(NAME libcamera_kernel_vimc
        COMMAND "${CMAKE_CURRENT_SOURCE_DIR}/kernel/run-in-vm.sh" --vimc
                "$<TARGET_FILE:microvol_libcamera_kernel_tests>")
    set_tests_properties(libcamera_kernel_vimc PROPERTIES LABELS kernel SKIP_RETURN_CODE 77
        TIMEOUT 900)
endif()

# The daemon's slice store: SQLite catalog + slice files, crash safety under SIGKILL.
find_package(SQLite3 REQUIRED)
microvol_gtest(microvol_store_tests LABEL unit
    SOURCES unit/store_test.cpp unit/export_journal_test.cpp
    LIBRARIES
        microvol_store
        microvol_test_support
        OpenImageIO::OpenImageIO
        SQLite::SQLite3
        nlohmann_json::nlohmann_json)

# The parameter tables: processing (the API message and the catalog), render and mesh (the CLI's
# options and the API message both ways, with the daemon's rules on top).
microvol_gtest(microvol_rpc_tests LABEL unit
    SOURCES unit/parameter_tables_test.cpp unit/processing_fields_test.cpp
    LIBRARIES microvol_api microvol_rpc microvol_store microvol_volume_parameters)

# The live volume's stack within its memory budget (the daemon's session library).
microvol_gtest(microvol_live_stack_tests LABEL unit
    SOURCES unit/live_stack_test.cpp
    LIBRARIES microvol_session microvol_test_support)

microvol_gtest(microvol_daemon_config_tests LABEL unit
    SOURCES unit/daemon_config_test.cpp
    LIBRARIES microvol_config fmt::fmt
    DEFINITIONS MICROVOL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# The CLI binary as a user runs it.
microvol_gtest(microvol_cli_tests LABEL cli NO_DISCOVER
    SOURCES unit/cli_test.cpp
    LIBRARIES microvol_test_support nlohmann_json::nlohmann_json
    DEFINITIONS
        MICROVOL_CLI="$<TARGET_FILE:microvol>"
        MICROVOL_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    STARTS microvol)
# serve-gige listens on 127.0.0.1's GVCP port like the Aravis conformance cases: one at a time.
gtest_discover_tests(microvol_cli_tests TEST_FILTER "-*Gige*" PROPERTIES LABELS cli)
gtest_discover_tests(microvol_cli_tests TEST_FILTER "*Gige*" PROPERTIES LABELS cli
    RESOURCE_LOCK gige-loopback)

# The real microvold on a temporary socket, with the real gRPC client and the CLI.
find_package(PkgConfig REQUIRED)
pkg_check_modules(TEST_HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)  # the gateway's HTTP client
microvol_gtest(microvol_integration_tests LABEL integration
    SOURCES
        integration/daemon_test.cpp
        integration/live_volume_test.cpp
        integration/python_client_test.cpp
        integration/remote_access_test.cpp
        integration/slice_editing_test.cpp
        integration/store_render_test.cpp
        integration/web_gateway_test.cpp
        integration/whole_slide_session_test.cpp
    LIBRARIES
        PkgConfig::TEST_HTTPLIB
        SQLite::SQLite3  # a test alters the catalog while the daemon is down
        microvol_proto
        microvol_test_support  # tests/data's locations; the slides of the whole-slide test
        opencv_imgcodecs
        opencv_imgproc
        nlohmann_json::nlohmann_json
    DEFINITIONS
        MICROVOLD="$<TARGET_FILE:microvold>"
        MICROVOL_CLI="$<TARGET_FILE:microvol>"
        MICROVOL_PROJECT_VERSION="${PROJECT_VERSION}"
        MICROVOL_SAMPLE_SERIES="${CMAKE_CURRENT_SOURCE_DIR}/data/deepslice-glta/sections-50pc"
        MICROVOL_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
        MICROVOL_PYTHON_PATH="${PROJECT_BINARY_DIR}/clients/python"
    STARTS microvold microvol microvol_python_client)

# The browser interface in a real headless Chromium (Selenium), against the real microvold.
microvol_gtest(microvol_browser_tests LABEL browser
    SOURCES browser/web_ui_test.cpp
    LIBRARIES microvol_proto PkgConfig::TEST_HTTPLIB
    DEFINITIONS
        MICROVOLD="$<TARGET_FILE:microvold>"
        MICROVOL_SAMPLE_SERIES="${CMAKE_CURRENT_SOURCE_DIR}/data/deepslice-glta/sections-50pc"
        MICROVOL_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    STARTS microvold)

# The installed systemd unit's sandbox, rated by systemd itself: at most 3.0 ("OK"). 77: no
# systemd-analyze here (scripts/setup.sh installs it).
add_test(NAME SystemdUnit.ExposureAtMost3
    COMMAND sh -c "command -v systemd-analyze >/dev/null || { echo 'systemd-analyze is missing'; exit 77; }; systemd-analyze security --offline=true --threshold=30 \"$0\"" "${PROJECT_BINARY_DIR}/microvold.service")
set_tests_properties(SystemdUnit.ExposureAtMost3 PROPERTIES LABELS unit SKIP_RETURN_CODE 77)

# `cmake --install` into a temporary prefix: what it installs is there and runs.
add_test(NAME Install.ProgramsConfigUnitAndPythonClient
    COMMAND sh "${CMAKE_CURRENT_SOURCE_DIR}/tools/install_check.sh" "${PROJECT_BINARY_DIR}")
set_tests_properties(Install.ProgramsConfigUnitAndPythonClient PROPERTIES LABELS unit)

# The udev rules file as udev reads it (a private mount namespace; root). 77: cannot run here.
add_test(NAME Udev.TheRulesParse
    COMMAND sh "${CMAKE_CURRENT_SOURCE_DIR}/tools/udev_rules_check.sh"
            "${PROJECT_SOURCE_DIR}/config/udev/70-microvol.rules")
set_tests_properties(Udev.TheRulesParse PROPERTIES LABELS unit SKIP_RETURN_CODE 77)

# The installed unit under a real systemd (PID 1 of a systemd-nspawn container; root): started
# with its sandbox, serving captures, renders and exports, stopped cleanly. 77: cannot run here.
add_test(NAME Systemd.TheInstalledUnitStartsServesAndStops
    COMMAND sh "${CMAKE_CURRENT_SOURCE_DIR}/tools/systemd_boot_check.sh" "${PROJECT_BINARY_DIR}"
            "${CMAKE_CURRENT_SOURCE_DIR}/data/deepslice-glta/sections-50pc")
set_tests_properties(Systemd.TheInstalledUnitStartsServesAndStops PROPERTIES
    LABELS systemd SKIP_RETURN_CODE 77 TIMEOUT 400)

# Batch reconstruction on a real one-node Slurm that the test starts (slurm-wlm, munge; root).
# One cluster at a time (it takes the machine's cores).
microvol_gtest(microvol_cluster_tests LABEL cluster LOCK slurm
    SOURCES cluster/slurm_batch_test.cpp
    LIBRARIES microvol_test_support nlohmann_json::nlohmann_json
    DEFINITIONS MICROVOL_CLI="$<TARGET_FILE:microvol>"
    STARTS microvol)

# The layering is enforced by the build: probes compiled against microvol_stages and microvol_io
# only (built by the test, not by default).
add_library(layering_allowed OBJECT EXCLUDE_FROM_ALL layering/allowed.cpp)
target_link_libraries(layering_allowed PRIVATE microvol_stages microvol_io)
add_library(layering_forbidden OBJECT EXCLUDE_FROM_ALL layering/forbidden.cpp)
target_link_libraries(layering_forbidden PRIVATE microvol_stages microvol_io)
add_test(NAME Layering.ALibraryReachesOnlyTheHeadersOfWhatItLinks
    COMMAND sh "${CMAKE_CURRENT_SOURCE_DIR}/tools/layering_check.sh" "${PROJECT_BINARY_DIR}")
set_tests_properties(Layering.ALibraryReachesOnlyTheHeadersOfWhatItLinks PROPERTIES LABELS unit)
