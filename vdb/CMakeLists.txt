# cloud_vdb: everything that touches OpenVDB (level sets, density grids, VDB files).
add_library(cloud_vdb STATIC
    mesh_to_sdf.cpp
    grid_io.cpp
    dense_field.cpp
    shapes_io.cpp
    run_scene.cpp
    procedural.cpp
    render.cpp
    volumes.cpp
    study.cpp
    coverage.cpp
    nano_field.cpp
)
add_library(cloud::vdb ALIAS cloud_vdb)
target_link_libraries(cloud_vdb
    PUBLIC cloud_core cloud_backend OpenVDB::openvdb PNG::PNG
    PRIVATE cloud_warnings cloud_opt)
