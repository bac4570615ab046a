# Every external dependency is looked up here, once. All come from Debian packages (scripts/setup.sh).
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs calib3d)
find_package(assimp REQUIRED)
find_package(OpenGL REQUIRED COMPONENTS OpenGL EGL)
find_package(Threads REQUIRED)
find_package(CLI11 CONFIG QUIET)

# OpenBLAS (libopenblas-pthread-dev): the BLAS behind LibTorch's fp32 layers; the retrieval layer reports its kernel.
find_path(CBLAS_INCLUDE_DIR cblas.h PATHS /usr/include/x86_64-linux-gnu/openblas-pthread NO_DEFAULT_PATH)
find_library(OPENBLAS_LIBRARY NAMES openblas PATHS /usr/lib/x86_64-linux-gnu/openblas-pthread NO_DEFAULT_PATH)
if(NOT CBLAS_INCLUDE_DIR OR NOT OPENBLAS_LIBRARY)
  message(FATAL_ERROR "OpenBLAS (pthread) not found: run scripts/setup.sh (apt-get install libopenblas-pthread-dev)")
endif()
add_library(gigapose_openblas INTERFACE)
target_include_directories(gigapose_openblas INTERFACE ${CBLAS_INCLUDE_DIR})
target_link_libraries(gigapose_openblas INTERFACE ${OPENBLAS_LIBRARY})

# oneDNN's sgemm for the retrieval matmuls (libdnnl-dev; LibTorch already depends on libdnnl2). It picks its
# AVX-512 / AVX2 kernels at run time from CPUID, where Debian's OpenBLAS 0.3.21 falls back to SSE3 kernels on
# CPUs it does not know (docs/BENCHMARKS.md, "OpenBLAS kernel selection").
find_path(DNNL_INCLUDE_DIR oneapi/dnnl/dnnl.h)
find_library(DNNL_LIBRARY NAMES dnnl)
if(NOT DNNL_INCLUDE_DIR OR NOT DNNL_LIBRARY)
  message(FATAL_ERROR "oneDNN not found: run scripts/setup.sh (apt-get install libdnnl-dev)")
endif()
add_library(gigapose_dnnl INTERFACE)
target_include_directories(gigapose_dnnl INTERFACE ${DNNL_INCLUDE_DIR})
target_link_libraries(gigapose_dnnl INTERFACE ${DNNL_LIBRARY})

# LibTorch: only the nn layer (and tests that read .pt fixtures) may link it.
find_package(Torch REQUIRED)
# OpenMP (libgomp, LibTorch's threading): the nn layer gives its inference workers one intra-op thread each.
find_package(OpenMP REQUIRED COMPONENTS CXX)

if(GIGAPOSE_TESTS_ENABLED)
  find_package(GTest REQUIRED)
endif()
if(GIGAPOSE_BENCHMARKS_ENABLED)
  find_package(benchmark REQUIRED)
endif()
