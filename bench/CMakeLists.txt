add_executable(bench_sdf bench_sdf.cpp)
target_link_libraries(bench_sdf PRIVATE cloud_vdb cloud_warnings cloud_opt)
add_executable(bench_sim bench_sim.cpp)
target_link_libraries(bench_sim PRIVATE cloud_vdb cloud_warnings cloud_opt)
