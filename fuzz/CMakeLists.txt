# libFuzzer targets for the readers of untrusted files (docs/FUZZING.md). A separate CMake project, built with
# Debian's clang and lld (apt-get install clang-14 libclang-rt-14-dev lld-14) into its own folder by
# scripts/fuzz.sh:
#
#   cmake -S fuzz -B build-fuzz -G Ninja -DCMAKE_CXX_COMPILER=clang++-14
#   cmake --build build-fuzz --target ply_fuzzer
#
# It compiles only the library sources the readers need (not the layer libraries of the main build), every one
# of them with -fsanitize=fuzzer-no-link,address,undefined; the fuzzers link -fsanitize=fuzzer. Not part of the
# main build nor of CI.
cmake_minimum_required(VERSION 3.22)
project(gigapose_fuzz LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "the fuzzers need clang (libFuzzer): -DCMAKE_CXX_COMPILER=clang++-14")
endif()

get_filename_component(GP_ROOT "${CMAKE_CURRENT_SOURCE_DIR}/.." ABSOLUTE)
set(GP_SRC "${GP_ROOT}/src/gigapose")

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs)
find_package(assimp REQUIRED)
find_package(Torch REQUIRED)
find_package(Threads REQUIRED)

# Every source of this project is instrumented. -fno-sanitize-recover makes a UBSan report fatal (a crash that
# libFuzzer records); vptr is left out because LibTorch's classes come from an uninstrumented library.
set(GP_FUZZ_SANITIZERS address,undefined)
set(GP_FUZZ_FLAGS -fsanitize=fuzzer-no-link,${GP_FUZZ_SANITIZERS} -fno-sanitize-recover=all -fno-sanitize=vptr
    -fno-omit-frame-pointer -g -O1 -ffunction-sections -fdata-sections)
add_compile_options(${GP_FUZZ_FLAGS} -Wall -Wno-unused-parameter)
# lld with --gc-sections: the fuzzers link only what their readers reach.
find_program(GP_FUZZ_LLD NAMES ld.lld ld.lld-14)
if(NOT GP_FUZZ_LLD)
  message(FATAL_ERROR "the fuzzers link with lld: apt-get install lld-14")
endif()
add_link_options(--ld-path=${GP_FUZZ_LLD} -fsanitize=${GP_FUZZ_SANITIZERS} -Wl,--gc-sections)

# The readers and what they call, straight from the main tree.
add_library(fz_core STATIC
  ${GP_SRC}/util/check.cc ${GP_SRC}/util/file.cc ${GP_SRC}/util/half.cc ${GP_SRC}/util/logging.cc
  ${GP_SRC}/util/option_registry.cc
  ${GP_SRC}/geometry/camera.cc ${GP_SRC}/geometry/crop.cc ${GP_SRC}/geometry/rigid3.cc
  ${GP_SRC}/geometry/rotation.cc ${GP_SRC}/geometry/sim2.cc ${GP_SRC}/geometry/template_poses.cc
  ${GP_SRC}/mesh/ply_io.cc ${GP_SRC}/mesh/triangle_mesh.cc ${GP_SRC}/mesh/mesh_io.cc ${GP_SRC}/mesh/model_info.cc
  ${GP_SRC}/mesh/assimp_io.cc ${GP_SRC}/mesh/vrml_io.cc
  ${GP_SRC}/image/image_io.cc
  ${GP_SRC}/bop/bop_dataset.cc ${GP_SRC}/bop/results_csv.cc ${GP_SRC}/bop/detections.cc ${GP_SRC}/bop/example_image.cc
  ${GP_SRC}/pipeline/template_bank.cc
  ${GP_SRC}/exe/cli_io.cc)
target_include_directories(fz_core PUBLIC ${GP_ROOT}/src ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(fz_core PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json opencv_core opencv_imgproc
                      opencv_imgcodecs assimp::assimp Threads::Threads)

# The weight file reader (LibTorch).
add_library(fz_nn STATIC ${GP_SRC}/nn/weight_file.cc ${GP_SRC}/nn/network_architecture.cc)
target_link_libraries(fz_nn PUBLIC fz_core ${TORCH_LIBRARIES})
target_include_directories(fz_nn PUBLIC ${TORCH_INCLUDE_DIRS})

function(gigapose_add_fuzzer name)
  add_executable(${name} ${name}.cc)
  target_link_libraries(${name} PRIVATE ${ARGN})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
endfunction()

gigapose_add_fuzzer(ply_fuzzer fz_core)
gigapose_add_fuzzer(vrml_fuzzer fz_core)
gigapose_add_fuzzer(results_csv_fuzzer fz_core)
gigapose_add_fuzzer(detections_fuzzer fz_core)
gigapose_add_fuzzer(template_bank_fuzzer fz_core)
gigapose_add_fuzzer(template_bank_header_fuzzer fz_core)
gigapose_add_fuzzer(camera_fuzzer fz_core)
gigapose_add_fuzzer(weight_file_fuzzer fz_nn)
gigapose_add_fuzzer(weight_pickle_fuzzer fz_nn)
gigapose_add_fuzzer(example_json_fuzzer fz_core)

# Writes the binary seeds (tiny template banks and weight files) into fuzz/corpus/ (docs/FUZZING.md).
add_executable(make_seeds make_seeds.cc)
target_link_libraries(make_seeds PRIVATE fz_nn)
