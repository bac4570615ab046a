# The orchestration layer: onboarding -> template bank, PoseEstimator, feature backends.
gigapose_add_library(NAME gigapose_pipeline
  SRCS template_bank.cc
  PUBLIC_LINK_LIBS gigapose_geometry gigapose_util)

gigapose_add_test(NAME template_bank_test SRCS template_bank_test.cc LINK_LIBS gigapose_pipeline)
