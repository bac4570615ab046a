# The network layer: the only one that includes LibTorch headers. Public headers that the upper layers use
# (gigapose_networks.h, network_architecture.h, preprocess.h) are torch-free.

gigapose_add_library(NAME gigapose_nn
  SRCS ae_net.cc ae_network.cc dnnl_linear.cc gemm_peak.cc gigapose_networks.cc ist_net.cc mobilenet_v2.cc network_architecture.cc preprocess.cc
       pretrained_init.cc tfjs_mobilenet_v2.cc weight_file.cc
  PUBLIC_LINK_LIBS gigapose_geometry gigapose_util nlohmann_json::nlohmann_json opencv_core opencv_imgproc
  PRIVATE_LINK_LIBS ${TORCH_LIBRARIES} gigapose_dnnl OpenMP::OpenMP_CXX)

# Test-only: reads the reference .pt fixtures into plain arrays (torch-free header).
add_library(gigapose_pt_fixture STATIC pt_fixture.cc)
target_include_directories(gigapose_pt_fixture PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(gigapose_pt_fixture PUBLIC gigapose_util PRIVATE ${TORCH_LIBRARIES})

gigapose_add_test(NAME ae_net_test SRCS ae_net_test.cc LINK_LIBS gigapose_nn ${TORCH_LIBRARIES})
gigapose_add_test(NAME ist_net_test SRCS ist_net_test.cc LINK_LIBS gigapose_nn ${TORCH_LIBRARIES})
gigapose_add_test(NAME preprocess_test SRCS preprocess_test.cc LINK_LIBS gigapose_nn gigapose_pt_fixture)
gigapose_add_test(NAME weight_file_test SRCS weight_file_test.cc LINK_LIBS gigapose_nn ${TORCH_LIBRARIES})
gigapose_add_test(NAME gigapose_networks_test SRCS gigapose_networks_test.cc LINK_LIBS gigapose_nn ${TORCH_LIBRARIES})
gigapose_add_test(NAME convert_checkpoint_test SRCS convert_checkpoint_test.cc LINK_LIBS gigapose_nn ${TORCH_LIBRARIES})
gigapose_add_test(NAME ae_network_test SRCS ae_network_test.cc LINK_LIBS gigapose_nn ${TORCH_LIBRARIES})
gigapose_add_test(NAME tfjs_mobilenet_v2_test SRCS tfjs_mobilenet_v2_test.cc LINK_LIBS gigapose_nn ${TORCH_LIBRARIES})
gigapose_add_test(NAME dnnl_linear_test SRCS dnnl_linear_test.cc LINK_LIBS gigapose_nn ${TORCH_LIBRARIES})
gigapose_add_test(NAME gemm_peak_test SRCS gemm_peak_test.cc LINK_LIBS gigapose_nn)

gigapose_add_benchmark(NAME query_crops_benchmark SRCS query_crops_benchmark.cc LINK_LIBS gigapose_nn)
if(TARGET query_crops_benchmark)
  target_compile_definitions(query_crops_benchmark PRIVATE GIGAPOSE_SOURCE_DIR_PATH="${PROJECT_SOURCE_DIR}")
endif()
