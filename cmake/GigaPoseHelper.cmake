# gigapose_add_library(NAME n SRCS ... [PUBLIC_LINK_LIBS ...] [PRIVATE_LINK_LIBS ...])
# One static library per layer; the link lists keep the layers honest (a lower layer cannot
# include a higher one without the link failing).
function(gigapose_add_library)
  cmake_parse_arguments(ARG "" "NAME" "SRCS;PUBLIC_LINK_LIBS;PRIVATE_LINK_LIBS" ${ARGN})
  add_library(${ARG_NAME} STATIC ${ARG_SRCS})
  target_include_directories(${ARG_NAME} PUBLIC ${PROJECT_SOURCE_DIR}/src)
  target_link_libraries(${ARG_NAME} PUBLIC ${ARG_PUBLIC_LINK_LIBS} PRIVATE ${ARG_PRIVATE_LINK_LIBS})
endfunction()

# gigapose_add_test(NAME n SRCS ... LINK_LIBS ... [LABELS ...])
# One executable per test file, registered with CTest as <folder>/<name>.
function(gigapose_add_test)
  if(NOT GIGAPOSE_TESTS_ENABLED)
    return()
  endif()
  cmake_parse_arguments(ARG "" "NAME" "SRCS;LINK_LIBS;LABELS" ${ARGN})
  add_executable(${ARG_NAME} ${ARG_SRCS})
  target_link_libraries(${ARG_NAME} PRIVATE ${ARG_LINK_LIBS} gigapose_gtest_main GTest::gtest GTest::gmock)
  get_filename_component(folder ${CMAKE_CURRENT_SOURCE_DIR} NAME)
  add_test(NAME ${folder}/${ARG_NAME} COMMAND ${ARG_NAME})
  set_tests_properties(${folder}/${ARG_NAME} PROPERTIES
    ENVIRONMENT "OMP_WAIT_POLICY=passive;GIGAPOSE_SOURCE_DIR=${PROJECT_SOURCE_DIR}"
    LABELS "${folder};${ARG_LABELS}")
endfunction()

# gigapose_add_benchmark(NAME n SRCS ... LINK_LIBS ...): the shared main applies the runtime environment, unless
# the program has its own main() (which must call EnsureRuntimeEnvironment first).
function(gigapose_add_benchmark)
  if(NOT GIGAPOSE_BENCHMARKS_ENABLED)
    return()
  endif()
  cmake_parse_arguments(ARG "" "NAME" "SRCS;LINK_LIBS" ${ARGN})
  add_executable(${ARG_NAME} ${ARG_SRCS})
  target_link_libraries(${ARG_NAME} PRIVATE ${ARG_LINK_LIBS} gigapose_benchmark_main benchmark::benchmark)
endfunction()
