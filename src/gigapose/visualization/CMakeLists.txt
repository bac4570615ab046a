# Layer 'visualization': pictures for people: line plots (training and evaluation curves), the estimate picture
# (detection, correspondences, aligned template, pose contour). Above pipeline (it draws EstimateReports), below
# train; image files are written with image/image_io.h.
gigapose_add_library(NAME gigapose_visualization
  SRCS line_plot.cc visualization.cc
  PUBLIC_LINK_LIBS gigapose_pipeline gigapose_render gigapose_mesh gigapose_image gigapose_geometry gigapose_util
                   opencv_core opencv_imgproc)

gigapose_add_test(NAME line_plot_test SRCS line_plot_test.cc LINK_LIBS gigapose_visualization)
