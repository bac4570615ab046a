# Layer 'estimators': see docs/ARCHITECTURE.md. Torch-free.
gigapose_add_library(NAME gigapose_estimators
  SRCS ransac.cc pose_recovery.cc pnp_pose.cc coarse_pose.cc silhouette_score.cc
  PUBLIC_LINK_LIBS gigapose_retrieval gigapose_geometry ${OpenCV_LIBS})

gigapose_add_test(NAME ransac_test SRCS ransac_test.cc LINK_LIBS gigapose_estimators gigapose_pt_fixture)
gigapose_add_test(NAME pose_recovery_test SRCS pose_recovery_test.cc LINK_LIBS gigapose_estimators gigapose_pt_fixture)
gigapose_add_test(NAME pnp_pose_test SRCS pnp_pose_test.cc LINK_LIBS gigapose_estimators)
gigapose_add_benchmark(NAME coarse_pose_benchmark SRCS coarse_pose_benchmark.cc LINK_LIBS gigapose_estimators)
gigapose_add_test(NAME silhouette_score_test SRCS silhouette_score_test.cc LINK_LIBS gigapose_estimators)
