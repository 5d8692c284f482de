add_executable(bench_sdf bench_sdf.cpp)
target_link_libraries(bench_sdf PRIVATE cloud_vdb cloud_warnings cloud_opt)
