add_executable(cloudmorph
    cloudmorph/main.cpp
    cloudmorph/cmd_mesh2sdf.cpp
    cloudmorph/cmd_info.cpp
    cloudmorph/cmd_simulate.cpp
    cloudmorph/cmd_shape.cpp
    cloudmorph/cmd_render.cpp
    cloudmorph/cmd_plot.cpp
    cloudmorph/cmd_study.cpp
    cloudmorph/cmd_coverage.cpp
)
target_link_libraries(cloudmorph PRIVATE cloud_vdb cloud_backend CLI11::CLI11 cloud_warnings cloud_opt)
