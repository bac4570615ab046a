gigapose_add_library(NAME gigapose_util
  SRCS check.cc file.cc half.cc logging.cc option_registry.cc progress_bar.cc runtime_env.cc statistics.cc worker_pool.cc
  PUBLIC_LINK_LIBS nlohmann_json::nlohmann_json Threads::Threads)

if(GIGAPOSE_TESTS_ENABLED)
  add_library(gigapose_gtest_main STATIC gtest_main.cc testing.cc)
  target_link_libraries(gigapose_gtest_main PUBLIC gigapose_util GTest::gtest)
  target_compile_definitions(gigapose_gtest_main PRIVATE GIGAPOSE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()

if(GIGAPOSE_BENCHMARKS_ENABLED)
  add_library(gigapose_benchmark_main STATIC benchmark_main.cc)
  target_link_libraries(gigapose_benchmark_main PUBLIC gigapose_util benchmark::benchmark)
endif()

gigapose_add_test(NAME util_test SRCS util_test.cc LINK_LIBS gigapose_util)
gigapose_add_test(NAME worker_pool_test SRCS worker_pool_test.cc LINK_LIBS gigapose_util)
