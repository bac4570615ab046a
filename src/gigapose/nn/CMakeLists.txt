# The network layer: the only one that includes LibTorch headers.

# Test-only: reads the reference .pt fixtures into plain arrays (torch-free header).
add_library(gigapose_pt_fixture STATIC pt_fixture.cc)
target_include_directories(gigapose_pt_fixture PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(gigapose_pt_fixture PUBLIC gigapose_util PRIVATE ${TORCH_LIBRARIES})
