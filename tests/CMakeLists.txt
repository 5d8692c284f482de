find_package(Catch2 2 REQUIRED)
include(Catch)

add_executable(cloud_tests
    test_main.cpp
    test_params.cpp
    test_kernels.cpp
    test_neighbors.cpp
    test_sdf.cpp
    test_cli_mesh2sdf.cpp
    test_sim.cpp
    test_scene.cpp
    test_phase.cpp
    test_volumes.cpp
    test_checkpoint.cpp
    test_study.cpp
    test_corpus.cpp
    test_controllers.cpp
    test_microphysics.cpp
    test_arrival.cpp
    test_golden.cpp
    test_splat.cpp
)
target_link_libraries(cloud_tests PRIVATE cloud_vdb cloud_backend cloud_fuzz_inputs Catch2::Catch2 cloud_warnings cloud_opt)
target_compile_definitions(cloud_tests PRIVATE
    CLOUD_CLI="$<TARGET_FILE:cloudmorph>"
    CLOUD_DATA_DIR="${PROJECT_SOURCE_DIR}/data"
    CLOUD_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    # the golden checksums (test_golden.cpp) hold for this build only
    CLOUD_GOLDEN_REFERENCE_BUILD=$<AND:$<CONFIG:Release>,$<STREQUAL:${CLOUD_MARCH},x86-64-v3>,$<CXX_COMPILER_ID:GNU>>)
add_dependencies(cloud_tests cloudmorph)
# catch_discover_tests hands ctest a CMake list: a ';' in a test case's name splits it into
# entries that match no test case, which ctest then counts as passed without running anything.
file(GLOB cloud_test_sources ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
foreach(src ${cloud_test_sources})
    file(READ ${src} text)
    string(REGEX MATCH "TEST_CASE\\(\"[^\"]*;[^\"]*\"" bad "${text}")
    if(bad)
        message(FATAL_ERROR "${src}: a test case's name holds ';', which ctest would split (never running it): ${bad}")
    endif()
endforeach()
catch_discover_tests(cloud_tests TEST_SPEC "~[stability]~[meshes]")

# Tests of the optional public meshes ([meshes]: Stanford bunny, dragon, ...), found at run time
# ($CLOUD_MESH_DIR, else ../shared/data/meshes beside the source tree): label "meshes", and a
# skip (exit 77, "skipped: NAME not found (scripts/fetch_meshes.sh)") where a mesh is missing.
catch_discover_tests(cloud_tests TEST_SPEC "[meshes]~[stability]" TEST_PREFIX "meshes: " TEST_LIST cloud_mesh_tests
    PROPERTIES LABELS meshes SKIP_RETURN_CODE 77)

# The stability suite: its own executable run and ctest label.
add_executable(cloud_stability_tests test_main.cpp test_stability.cpp)
target_link_libraries(cloud_stability_tests PRIVATE cloud_vdb cloud_backend Catch2::Catch2 cloud_warnings cloud_opt)
target_compile_definitions(cloud_stability_tests PRIVATE CLOUD_CLI="$<TARGET_FILE:cloudmorph>"
    CLOUD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
catch_discover_tests(cloud_stability_tests TEST_SPEC "~[meshes]" TEST_PREFIX "stability: " PROPERTIES LABELS stability)
# Its [meshes] cases: one label that both `ctest -L stability` and `ctest -L meshes` match
# (ctest matches labels as regular expressions; catch_discover_tests passes a single label).
catch_discover_tests(cloud_stability_tests TEST_SPEC "[meshes]" TEST_PREFIX "stability: " TEST_LIST cloud_stability_mesh_tests
    PROPERTIES LABELS stability-meshes SKIP_RETURN_CODE 77)

# The same [meshes] cases without their meshes (an empty CLOUD_MESH_DIR): each must skip by name.
add_test(NAME meshes_absent COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_meshes_absent.sh
    $<TARGET_FILE:cloud_tests> $<TARGET_FILE:cloud_stability_tests>)
set_tests_properties(meshes_absent PROPERTIES LABELS meshes-absent)

if(CLOUD_HAVE_CUDA)
    # GPU tests: their own executable; exits 77 ("skipped: no CUDA device") without a GPU.
    # CPU vs GPU: kernels, the first steps, per-frame metrics of scenes, phase invariants.
    add_executable(cloud_cuda_tests cuda/test_cuda_main.cpp cuda/test_cuda.cu cuda/test_cuda_sim.cpp)
    set_source_files_properties(cuda/test_cuda.cu PROPERTIES OBJECT_DEPENDS "${CLOUD_DEVICE_HEADERS}")  # cuda/CMakeLists.txt
    target_link_libraries(cloud_cuda_tests PRIVATE cloud_vdb cloud_cuda Catch2::Catch2)
    target_compile_options(cloud_cuda_tests PRIVATE $<$<COMPILE_LANGUAGE:CUDA>:--extended-lambda --expt-relaxed-constexpr>)
    add_test(NAME cuda COMMAND cloud_cuda_tests)
    set_tests_properties(cuda PROPERTIES SKIP_RETURN_CODE 77 LABELS gpu)
endif()

# External renderers (Blender, Mitsuba 3): skipped with a message when neither is installed.
add_test(NAME external_renderers COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_renderers.sh $<TARGET_FILE:cloudmorph>)
set_tests_properties(external_renderers PROPERTIES SKIP_RETURN_CODE 77 LABELS renderers)

# A full disk (tmpfs): clear error, earlier frames intact, resumable. Skipped where no tmpfs can be mounted.
add_test(NAME full_disk COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_full_disk.sh $<TARGET_FILE:cloudmorph>)
set_tests_properties(full_disk PROPERTIES SKIP_RETURN_CODE 77 LABELS reliability)
