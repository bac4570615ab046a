# The orchestration layer: onboarding -> template bank, PoseEstimator, feature backends, PoseRefiner, BOP runs.
gigapose_add_library(NAME gigapose_pipeline
  SRCS angle_search.cc bop_evaluation.cc bop_inference.cc bop_resume.cc estimator_options.cc feature_backend.cc network_backend.cc onboarding.cc
       oracle_backend.cc pose_estimator.cc pose_refiner.cc report_json.cc rotated_crop.cc template_bank.cc
  PUBLIC_LINK_LIBS gigapose_estimators gigapose_retrieval gigapose_eval gigapose_nn gigapose_render gigapose_mesh
                   gigapose_geometry gigapose_util ${OpenCV_LIBS})

gigapose_add_test(NAME template_bank_test SRCS template_bank_test.cc LINK_LIBS gigapose_pipeline)
gigapose_add_test(NAME oracle_pipeline_test SRCS oracle_pipeline_test.cc LINK_LIBS gigapose_pipeline)
gigapose_add_test(NAME pose_estimator_test SRCS pose_estimator_test.cc LINK_LIBS gigapose_pipeline)
gigapose_add_test(NAME bop_inference_test SRCS bop_inference_test.cc LINK_LIBS gigapose_pipeline)
gigapose_add_test(NAME inplane_invariance_test SRCS inplane_invariance_test.cc LINK_LIBS gigapose_pipeline gigapose_render)
gigapose_add_test(NAME precision_agreement_test SRCS precision_agreement_test.cc LINK_LIBS gigapose_pipeline gigapose_render)
gigapose_add_test(NAME inter_op_agreement_test SRCS inter_op_agreement_test.cc LINK_LIBS gigapose_pipeline gigapose_render)
gigapose_add_test(NAME angle_search_test SRCS angle_search_test.cc LINK_LIBS gigapose_pipeline)
gigapose_add_test(NAME rotated_crop_test SRCS rotated_crop_test.cc LINK_LIBS gigapose_pipeline)
gigapose_add_test(NAME onboarding_test SRCS onboarding_test.cc LINK_LIBS gigapose_pipeline gigapose_render)
gigapose_add_benchmark(NAME onboarding_benchmark SRCS onboarding_benchmark.cc LINK_LIBS gigapose_pipeline)
if(TARGET onboarding_benchmark)
  target_compile_definitions(onboarding_benchmark PRIVATE GIGAPOSE_SOURCE_DIR_PATH="${PROJECT_SOURCE_DIR}")
endif()
gigapose_add_benchmark(NAME pose_estimator_benchmark SRCS pose_estimator_benchmark.cc LINK_LIBS gigapose_pipeline gigapose_render)
if(TARGET pose_estimator_benchmark)
  target_compile_definitions(pose_estimator_benchmark PRIVATE GIGAPOSE_SOURCE_DIR_PATH="${PROJECT_SOURCE_DIR}")
endif()
