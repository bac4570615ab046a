# Layer 'model_eval': the held-out evaluation of a trained model (`gigapose eval-model`, docs/MODEL.md): object
# sets, queries rendered by the training query renderer, metrics, reports. Above train (it uses its query renderer
# and keypoint formulas), below exe.
gigapose_add_library(NAME gigapose_model_eval
  SRCS evaluation_objects.cc evaluation_report.cc model_evaluation.cc
  PUBLIC_LINK_LIBS gigapose_train gigapose_visualization gigapose_pipeline gigapose_eval gigapose_bop gigapose_nn gigapose_mesh
                   gigapose_geometry gigapose_util)

gigapose_add_test(NAME model_evaluation_test SRCS model_evaluation_test.cc LINK_LIBS gigapose_model_eval)
