# The command-line layer: thin Run* functions over the library layers.
gigapose_add_library(NAME gigapose_exe
  SRCS commands.cc
  PUBLIC_LINK_LIBS gigapose_util)
target_compile_definitions(gigapose_exe PRIVATE GIGAPOSE_VERSION="${PROJECT_VERSION}")

gigapose_add_test(NAME exe_test SRCS exe_test.cc LINK_LIBS gigapose_exe)
