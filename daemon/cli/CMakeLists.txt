# microvol: the CLI. Offline subcommands link the pipeline; the online ones use the generated
# gRPC client.
add_executable(microvol
    camera_commands.cpp
    chain_options.cpp
    daemon_client.cpp
    export_command.cpp
    input_file.cpp
    live_volume_commands.cpp
    main.cpp
    online_commands.cpp
    process_command.cpp
    register_command.cpp
    registration_options.cpp
    report.cpp
    segment_command.cpp
    series_zones.cpp
    slice_commands.cpp
    slide_command.cpp
    terminal_progress.cpp
    token_command.cpp
    volume_commands.cpp
    zones_command.cpp
)
target_link_libraries(microvol PRIVATE
    microvol_pipeline
    microvol_drivers
    microvol_proto
    microvol_config
    microvol_version
    CLI11::CLI11
    nlohmann_json::nlohmann_json
    TBB::tbb
)
microvol_set_warnings(microvol)
