# Layer 'eval': BOP pose errors and the BOP19 evaluator (see docs/ARCHITECTURE.md).
gigapose_add_library(NAME gigapose_eval
  SRCS pose_error.cc bop19_evaluator.cc
  PUBLIC_LINK_LIBS gigapose_bop gigapose_mesh gigapose_geometry gigapose_util ${OpenCV_LIBS})

gigapose_add_test(NAME pose_error_test SRCS pose_error_test.cc LINK_LIBS gigapose_eval)
gigapose_add_test(NAME bop19_evaluator_test SRCS bop19_evaluator_test.cc LINK_LIBS gigapose_eval)
gigapose_add_test(NAME bop19_vsd_render_test SRCS bop19_vsd_render_test.cc LINK_LIBS gigapose_eval gigapose_render)
gigapose_add_benchmark(NAME bop19_evaluator_benchmark SRCS bop19_evaluator_benchmark.cc
  LINK_LIBS gigapose_eval gigapose_render)
