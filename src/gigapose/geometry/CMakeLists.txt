gigapose_add_library(NAME gigapose_geometry
  SRCS camera.cc crop.cc rigid3.cc rotation.cc sim2.cc template_poses.cc
  PUBLIC_LINK_LIBS gigapose_util Eigen3::Eigen opencv_core)

gigapose_add_test(NAME geometry_test SRCS geometry_test.cc LINK_LIBS gigapose_geometry)
gigapose_add_test(NAME template_poses_test SRCS template_poses_test.cc LINK_LIBS gigapose_geometry)
gigapose_add_test(NAME crop_test SRCS crop_test.cc LINK_LIBS gigapose_geometry)
