# cloud_core: parameters, errors, kernels, particles, the parallel-for (TBB side), meshes,
# the Embree inside test. No OpenVDB here (that lives in vdb/).
add_library(cloud_core STATIC
    params.cpp
    mesh_io.cpp
    mesh_query.cpp
    fileutil.cpp
    shapes.cpp
    neighbor_grid.cpp
    simulation.cpp
    arrival.cpp
    simulation_controllers.cpp
    controllers.cpp
    phase.cpp
    microphysics.cpp
    splat.cpp
    scene.cpp
    plot.cpp
)
add_library(cloud::core ALIAS cloud_core)
target_include_directories(cloud_core PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_definitions(cloud_core PUBLIC CLOUD_VERSION="${PROJECT_VERSION}")
target_link_libraries(cloud_core
    PUBLIC TBB::tbb nlohmann_json::nlohmann_json
    PRIVATE embree assimp::assimp Eigen3::Eigen cloud_warnings cloud_opt)
