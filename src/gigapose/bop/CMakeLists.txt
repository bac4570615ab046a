# Layer 'bop': BOP datasets, CNOS detections, results CSV (see docs/ARCHITECTURE.md).
gigapose_add_library(NAME gigapose_bop
  SRCS bop_dataset.cc results_csv.cc detections.cc gt_detections.cc example_image.cc
  PUBLIC_LINK_LIBS gigapose_mesh gigapose_image gigapose_geometry gigapose_util ${OpenCV_LIBS} nlohmann_json::nlohmann_json)

gigapose_add_test(NAME bop_dataset_test SRCS bop_dataset_test.cc LINK_LIBS gigapose_bop)
gigapose_add_test(NAME results_csv_test SRCS results_csv_test.cc LINK_LIBS gigapose_bop)
gigapose_add_test(NAME detections_test SRCS detections_test.cc LINK_LIBS gigapose_bop)
gigapose_add_test(NAME example_image_test SRCS example_image_test.cc LINK_LIBS gigapose_bop)
