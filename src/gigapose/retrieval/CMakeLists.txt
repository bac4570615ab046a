# Layer 'retrieval': see docs/ARCHITECTURE.md. Torch-free.
gigapose_add_library(NAME gigapose_retrieval
  SRCS local_similarity.cc cell_aligned_similarity.cc
  PUBLIC_LINK_LIBS gigapose_geometry gigapose_dnnl gigapose_openblas)

gigapose_add_test(NAME local_similarity_test SRCS local_similarity_test.cc
  LINK_LIBS gigapose_retrieval gigapose_pt_fixture)
gigapose_add_test(NAME cell_aligned_similarity_test SRCS cell_aligned_similarity_test.cc
  LINK_LIBS gigapose_retrieval)
gigapose_add_benchmark(NAME local_similarity_benchmark SRCS local_similarity_benchmark.cc
  LINK_LIBS gigapose_retrieval)
