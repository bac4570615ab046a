# Layer 'train': GigaPose training (losses, GT correspondences, augmentation, pair sampling, trainer).
# Sits above nn, render, retrieval, pipeline and visualization, below model_eval; links LibTorch for the losses
# and the trainer.
gigapose_add_library(NAME gigapose_train
  SRCS augmentation.cc keypoint_sampler.cc losses.cc pair_sampler.cc train_options.cc trainer.cc training_batch.cc
       training_data.cc training_plot.cc validation.cc
  PUBLIC_LINK_LIBS gigapose_visualization gigapose_pipeline gigapose_eval gigapose_retrieval gigapose_nn gigapose_render gigapose_mesh opencv_imgcodecs gigapose_geometry gigapose_util ${TORCH_LIBRARIES})

gigapose_add_test(NAME losses_test SRCS losses_test.cc LINK_LIBS gigapose_train)
gigapose_add_test(NAME keypoint_sampler_test SRCS keypoint_sampler_test.cc LINK_LIBS gigapose_train)
gigapose_add_test(NAME augmentation_test SRCS augmentation_test.cc LINK_LIBS gigapose_train)
gigapose_add_test(NAME training_data_test SRCS training_data_test.cc LINK_LIBS gigapose_train)
gigapose_add_test(NAME pair_sampler_test SRCS pair_sampler_test.cc LINK_LIBS gigapose_train)
gigapose_add_test(NAME trainer_test SRCS trainer_test.cc LINK_LIBS gigapose_train)
gigapose_add_test(NAME training_batch_test SRCS training_batch_test.cc LINK_LIBS gigapose_train)
gigapose_add_test(NAME validation_test SRCS validation_test.cc LINK_LIBS gigapose_train)
gigapose_add_test(NAME training_plot_test SRCS training_plot_test.cc LINK_LIBS gigapose_train)
gigapose_add_test(NAME train_options_test SRCS train_options_test.cc LINK_LIBS gigapose_train)
