# microvol: the CLI, in libraries that keep its two halves apart (each reaches only the headers
# of what it links, cmake/MicrovolHeaders.cmake):
#   common   what every command uses: the command table, error reports, input files, progress
#   online   commands that only talk to microvold: the gRPC client and the generated API, no
#            image pipeline (files received are written as they come)
#   offline  commands that never talk to microvold: the pipeline, here, on files (their 2D
#            chain and registration rules from the session's processing tables)
#   tables   a parameter table's options on a command (daemon/parameters/parameter_field.h:
#            processing, render, mesh)
# The program itself: main and the commands that do either (render, export, snap, import,
# token), linking both halves.
add_library(microvol_cli_common STATIC common/help_formatter.cpp common/input_file.cpp
                                       common/report.cpp common/terminal_progress.cpp)
target_link_libraries(microvol_cli_common PUBLIC microvol_core CLI11::CLI11)
microvol_headers(microvol_cli_common PUBLIC daemon/cli/common)
microvol_set_warnings(microvol_cli_common)

add_library(microvol_cli_tables INTERFACE)
target_link_libraries(microvol_cli_tables INTERFACE microvol_parameters CLI11::CLI11)
microvol_headers(microvol_cli_tables INTERFACE daemon/cli/tables)

add_library(microvol_cli_online STATIC
    online/camera_preview_command.cpp
    online/daemon_client.cpp
    online/live_export.cpp
    online/live_volume_commands.cpp
    online/online_commands.cpp
    online/session_options.cpp
)
target_link_libraries(microvol_cli_online
    PUBLIC microvol_cli_common microvol_proto nlohmann_json::nlohmann_json
    PRIVATE microvol_api microvol_cli_tables microvol_io microvol_parameters
)
microvol_headers(microvol_cli_online PUBLIC daemon/cli/online)
microvol_set_warnings(microvol_cli_online)

add_library(microvol_cli_offline STATIC
    offline/batch_command.cpp
    offline/batch_plan.cpp
    offline/batch_tasks.cpp
    offline/build_command.cpp
    offline/build_options.cpp
    offline/chain_options.cpp
    offline/export_file.cpp
    offline/process_command.cpp
    offline/register_command.cpp
    offline/render_file.cpp
    offline/segment_command.cpp
    offline/series_volume.cpp
    offline/series_zones.cpp
    offline/slide_command.cpp
    offline/slurm.cpp
    offline/volume_input.cpp
    offline/zones_command.cpp
)
target_link_libraries(microvol_cli_offline
    PUBLIC microvol_cli_common microvol_cli_tables microvol_io microvol_parameters microvol_register
           microvol_render microvol_stages microvol_volume
           nlohmann_json::nlohmann_json
    PRIVATE microvol_build microvol_export TBB::tbb
)
microvol_headers(microvol_cli_offline PUBLIC daemon/cli/offline)
microvol_set_warnings(microvol_cli_offline)

add_executable(microvol
    camera_commands.cpp
    export_command.cpp
    main.cpp
    slice_commands.cpp
    render_command.cpp
    token_command.cpp
)
target_link_libraries(microvol PRIVATE
    microvol_api
    microvol_cli_offline
    microvol_cli_online
    microvol_cli_tables
    microvol_config
    microvol_drivers
    microvol_export
    microvol_version
    microvol_volume_parameters
)
microvol_set_warnings(microvol)
