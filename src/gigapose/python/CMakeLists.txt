# The Python module `gigapose` (docs/PYTHON.md): the pybind11 extension gigapose._gigapose over the library, plus the
# pure-Python parts of python/gigapose/, assembled into <build>/python/gigapose/ (PYTHONPATH=<build>/python).
# Built only when pybind11 (Debian pybind11-dev) and the Python development files (python3-dev) are found.
option(GIGAPOSE_PYTHON "Build the Python module (needs pybind11-dev)" ON)
if(NOT GIGAPOSE_PYTHON)
  return()
endif()

# Debian's interpreter (the one with python3-numpy), not whatever python3 comes first on PATH (e.g. pyenv), unless
# the caller names one (-DPython3_EXECUTABLE=..., as python/setup.py does).
if(NOT Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3)
endif()
find_package(Python3 COMPONENTS Interpreter Development.Module QUIET)
if(Python3_FOUND)
  find_package(pybind11 2.6 CONFIG QUIET)
endif()
if(NOT Python3_FOUND OR NOT pybind11_FOUND)
  message(STATUS "gigapose: pybind11 or the Python development files not found: the Python module is not built "
                 "(apt-get install pybind11-dev python3-dev)")
  return()
endif()
message(STATUS "gigapose: Python module for ${Python3_EXECUTABLE} (${Python3_VERSION}), pybind11 ${pybind11_VERSION}")

set(GIGAPOSE_PYTHON_DIR ${PROJECT_BINARY_DIR}/python CACHE INTERNAL "")
set(package_dir ${GIGAPOSE_PYTHON_DIR}/gigapose)

pybind11_add_module(_gigapose MODULE module.cc bop_bindings.cc convert.cc)
target_link_libraries(_gigapose PRIVATE gigapose_exe gigapose_pipeline gigapose_bop gigapose_util)
target_compile_definitions(_gigapose PRIVATE GIGAPOSE_VERSION="${PROJECT_VERSION}"
                                             GIGAPOSE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
set_target_properties(_gigapose PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${package_dir})

# The pure-Python files, copied beside the extension (re-copied when they change).
file(GLOB python_sources CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/python/gigapose/*.py)
set(copied)
foreach(source ${python_sources})
  get_filename_component(name ${source} NAME)
  add_custom_command(OUTPUT ${package_dir}/${name}
                     COMMAND ${CMAKE_COMMAND} -E copy_if_different ${source} ${package_dir}/${name}
                     DEPENDS ${source} COMMENT "python/gigapose/${name}")
  list(APPEND copied ${package_dir}/${name})
endforeach()
add_custom_target(gigapose_python_files ALL DEPENDS ${copied})
add_dependencies(_gigapose gigapose_python_files)
