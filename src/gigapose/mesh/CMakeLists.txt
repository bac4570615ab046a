gigapose_add_library(NAME gigapose_mesh
  SRCS model_info.cc triangle_mesh.cc
  PUBLIC_LINK_LIBS gigapose_geometry)

gigapose_add_test(NAME triangle_mesh_test SRCS triangle_mesh_test.cc LINK_LIBS gigapose_mesh)
