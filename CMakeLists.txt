cmake_minimum_required(VERSION 3.22)
project(gigapose LANGUAGES CXX VERSION 0.1.0)

# GigaPose (CVPR 2024) in C++: see README.md and docs/ARCHITECTURE.md.

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(GIGAPOSE_TESTS_ENABLED "Build the GoogleTest suite" ON)
option(GIGAPOSE_BENCHMARKS_ENABLED "Build the Google Benchmark programs" ON)
option(GIGAPOSE_WERROR "Treat warnings as errors" OFF)

include(cmake/FindDependencies.cmake)
include(cmake/GigaPoseHelper.cmake)

if(GIGAPOSE_TESTS_ENABLED)
  enable_testing()
endif()

add_compile_options(-Wall -Wextra -Wno-unused-parameter)
if(GIGAPOSE_WERROR)
  add_compile_options(-Werror)
endif()

# Where the tests find ../shared (overridable with the GIGAPOSE_SHARED_DIR environment variable).
set(GIGAPOSE_SOURCE_DIR "${CMAKE_CURRENT_SOURCE_DIR}")

add_subdirectory(src/gigapose)
add_subdirectory(apps)
# The Python module (import gigapose; docs/PYTHON.md), built into <build>/python when pybind11 is found.
add_subdirectory(src/gigapose/python)

if(GIGAPOSE_TESTS_ENABLED)
  # The in-repository fixtures (testdata/) against the ../shared files they were made from (testdata/README.md);
  # reported skipped (exit 77) without ../shared or python3-torch.
  add_test(NAME testdata/make_subsets_check COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/testdata/make_subsets.py --check)
  set_tests_properties(testdata/make_subsets_check PROPERTIES SKIP_RETURN_CODE 77 LABELS testdata)
endif()
