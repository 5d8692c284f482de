# cloud_core: Algorithm 1 and what it reads, one folder a stage (docs/ARCHITECTURE.md):
# core/ (errors, parameters, the parallel-for), sph/ (kernels, lanes, neighbours), geometry/
# (meshes, SDF fields, shapes), control/ (the paper's force, the comparison controllers, the
# arrival guide), pbf/ (the step and its passes), phase/ (phase transitions, microphysics),
# splat/ and scene/ (scenes, metrics, checkpoints). No OpenVDB here (that lives in vdb/).
add_library(cloud_core STATIC
    core/params.cpp
    geometry/mesh_io.cpp
    geometry/mesh_query.cpp
    core/fileutil.cpp
    geometry/shapes.cpp
    sph/neighbor_grid.cpp
    pbf/simulation.cpp
    control/arrival.cpp
    pbf/simulation_controllers.cpp
    control/controllers.cpp
    phase/phase.cpp
    phase/microphysics.cpp
    splat/splat.cpp
    scene/scene.cpp
    scene/checkpoint.cpp
    core/plot.cpp
)
add_library(cloud::core ALIAS cloud_core)
target_include_directories(cloud_core PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_definitions(cloud_core PUBLIC CLOUD_VERSION="${PROJECT_VERSION}")
target_link_libraries(cloud_core
    PUBLIC TBB::tbb nlohmann_json::nlohmann_json
    PRIVATE embree assimp::assimp Eigen3::Eigen cloud_warnings cloud_opt)
