# Layer 'image': image files (RGB read / write, masks), the one place that calls OpenCV's codecs for pictures.
gigapose_add_library(NAME gigapose_image
  SRCS image_io.cc
  PUBLIC_LINK_LIBS gigapose_util opencv_core
  PRIVATE_LINK_LIBS opencv_imgproc opencv_imgcodecs)

gigapose_add_test(NAME image_io_test SRCS image_io_test.cc LINK_LIBS gigapose_image opencv_imgcodecs)
