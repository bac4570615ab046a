# Layer 'render': see docs/ARCHITECTURE.md. Headless EGL/OpenGL rendering, template generation, synthetic scenes.
gigapose_add_library(NAME gigapose_render
  SRCS depth_render_function.cc egl_context.cc renderer.cc synthetic_scene.cc template_renderer.cc
  PUBLIC_LINK_LIBS gigapose_mesh opencv_core opencv_imgproc opencv_imgcodecs nlohmann_json::nlohmann_json
  PRIVATE_LINK_LIBS OpenGL::EGL OpenGL::OpenGL)
target_compile_definitions(gigapose_render PRIVATE GL_GLEXT_PROTOTYPES)

gigapose_add_test(NAME renderer_test SRCS renderer_test.cc LINK_LIBS gigapose_render)
gigapose_add_test(NAME template_renderer_test SRCS template_renderer_test.cc LINK_LIBS gigapose_render)
gigapose_add_benchmark(NAME render_benchmark SRCS render_benchmark.cc LINK_LIBS gigapose_render gigapose_util)
if(TARGET render_benchmark)
  target_compile_definitions(render_benchmark PRIVATE GIGAPOSE_DEFAULT_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared")
endif()
