# The command-line layer: thin Run* functions over the library layers.
gigapose_add_library(NAME gigapose_exe
  SRCS commands.cc mesh_info_command.cc render_templates_command.cc bop_eval_command.cc bench_nets_command.cc train_command.cc
       cli_io.cc estimate_command.cc model_defaults.cc onboard_command.cc bop_infer_command.cc
       eval_model_command.cc demo_command.cc convert_tfjs_command.cc
  PUBLIC_LINK_LIBS gigapose_util gigapose_mesh gigapose_render gigapose_eval gigapose_nn gigapose_model_eval gigapose_train gigapose_visualization gigapose_pipeline gigapose_image)
target_compile_definitions(gigapose_exe PRIVATE GIGAPOSE_VERSION="${PROJECT_VERSION}")

gigapose_add_test(NAME exe_test SRCS exe_test.cc LINK_LIBS gigapose_exe)
gigapose_add_test(NAME render_templates_command_test SRCS render_templates_command_test.cc LINK_LIBS gigapose_exe)
gigapose_add_test(NAME estimate_command_test SRCS estimate_command_test.cc LINK_LIBS gigapose_exe)
gigapose_add_test(NAME demo_command_test SRCS demo_command_test.cc LINK_LIBS gigapose_exe)
