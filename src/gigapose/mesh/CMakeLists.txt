gigapose_add_library(NAME gigapose_mesh
  SRCS assimp_io.cc mesh_io.cc model_info.cc ply_io.cc symmetry_detection.cc triangle_mesh.cc vrml_io.cc
  PUBLIC_LINK_LIBS gigapose_geometry opencv_core
  PRIVATE_LINK_LIBS opencv_imgproc opencv_imgcodecs assimp::assimp)

gigapose_add_test(NAME triangle_mesh_test SRCS triangle_mesh_test.cc LINK_LIBS gigapose_mesh)
gigapose_add_test(NAME ply_io_test SRCS ply_io_test.cc LINK_LIBS gigapose_mesh opencv_imgcodecs)
gigapose_add_test(NAME model_info_test SRCS model_info_test.cc LINK_LIBS gigapose_mesh)
gigapose_add_test(NAME mesh_io_test SRCS mesh_io_test.cc LINK_LIBS gigapose_mesh opencv_imgcodecs)
gigapose_add_test(NAME vrml_io_test SRCS vrml_io_test.cc LINK_LIBS gigapose_mesh)
gigapose_add_test(NAME symmetry_detection_test SRCS symmetry_detection_test.cc LINK_LIBS gigapose_mesh)
