# cloud_cuda: the CUDA side of the parallel-for and the device passes. No OpenVDB here.
add_library(cloud_cuda STATIC
    device.cu
    cuda_simulation.cu
    sdf_layouts.cu
)
add_library(cloud::cuda ALIAS cloud_cuda)
target_link_libraries(cloud_cuda PUBLIC cloud_core CUDA::cudart_static)
target_compile_options(cloud_cuda PRIVATE $<$<COMPILE_LANGUAGE:CUDA>:--extended-lambda --expt-relaxed-constexpr>)
set_target_properties(cloud_cuda PROPERTIES CUDA_SEPARABLE_COMPILATION OFF)

# nvcc 13 writes its depfile as "target : deps", which ninja 1.11 reads as no dependency at
# all, so a changed header would leave the device objects stale (and the ABI of the structs
# they share with the host code out of step). Every .cu file depends on every project header.
file(GLOB_RECURSE CLOUD_DEVICE_HEADERS CONFIGURE_DEPENDS
    ${PROJECT_SOURCE_DIR}/libcloud/*.h ${PROJECT_SOURCE_DIR}/cuda/*.h ${PROJECT_SOURCE_DIR}/cuda/*.cuh)
set(CLOUD_DEVICE_HEADERS ${CLOUD_DEVICE_HEADERS} PARENT_SCOPE)
set_source_files_properties(device.cu cuda_simulation.cu sdf_layouts.cu PROPERTIES OBJECT_DEPENDS "${CLOUD_DEVICE_HEADERS}")
