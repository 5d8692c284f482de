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
