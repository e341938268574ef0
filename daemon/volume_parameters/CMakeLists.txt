# microvol_volume_parameters: the tables of the render and the mesh export parameters
# (daemon/parameters/parameter_field.h) over the pipeline's own records, for the commands that go
# either way and the daemon's handlers.
add_library(microvol_volume_parameters STATIC mesh_fields.cpp render_fields.cpp)
target_link_libraries(microvol_volume_parameters
    PUBLIC microvol_export microvol_parameters microvol_render
)
microvol_headers(microvol_volume_parameters PUBLIC daemon/volume_parameters)
microvol_set_warnings(microvol_volume_parameters)
