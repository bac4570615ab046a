#include "gigapose/render/synthetic_scene.h"

#include "gigapose/geometry/rotation.h"
#include "gigapose/util/check.h"

namespace gigapose {

void SyntheticSceneOptions::Check() const {
  GP_CHECK(width > 0 && height > 0) << "synthetic scene size must be positive, got " << width << "x" << height;
  GP_CHECK(fx_min > 0 && fx_max >= fx_min) << "synthetic scene focal range must be positive, got [" << fx_min << ", "
                                           << fx_max << "]";
  GP_CHECK(object_size_min_px > 0 && object_size_max_px >= object_size_min_px)
      << "synthetic scene object size range invalid";
}

SyntheticScene RenderSyntheticScene(Renderer& renderer, int mesh_id, double diameter_mm,
                                    const SyntheticSceneOptions& options, std::mt19937& rng) {
  options.Check();
  std::uniform_real_distribution<double> u(0.0, 1.0);
  auto uniform = [&](double lo, double hi) { return lo + (hi - lo) * u(rng); };
  SyntheticScene scene;
  const double fx = uniform(options.fx_min, options.fx_max);
  scene.camera = CameraIntrinsics(fx, fx * uniform(0.99, 1.01),
                                  options.width / 2.0 + uniform(-options.principal_jitter_px, options.principal_jitter_px),
                                  options.height / 2.0 + uniform(-options.principal_jitter_px, options.principal_jitter_px),
                                  options.width, options.height);
  const double size_px = uniform(options.object_size_min_px, options.object_size_max_px);
  const double z = fx * diameter_mm / size_px;
  const double du = uniform(-options.max_offset_px, options.max_offset_px);
  const double dv = uniform(-options.max_offset_px, options.max_offset_px);
  const Eigen::Vector3d centre = scene.camera.Unproject(
      Eigen::Vector2d(scene.camera.cx + du, scene.camera.cy + dv), z);
  scene.cam_from_obj = Rigid3d(RandomRotation(u(rng), u(rng), u(rng)), centre);

  RenderRequest request;
  request.xyz = true;
  const Lighting previous = renderer.options().lighting;
  renderer.set_lighting(options.lighting);
  RenderResult result = renderer.Render({{mesh_id, scene.cam_from_obj}}, scene.camera, request);
  renderer.set_lighting(previous);
  scene.mask = result.ForegroundMask();
  scene.xyz = result.xyz;
  scene.depth = result.depth;
  scene.rgb = result.rgb.clone();
  if (options.noise_background) {
    cv::Mat noise(options.height, options.width, CV_8UC3);
    cv::randu(noise, cv::Scalar::all(0), cv::Scalar::all(255));
    noise.copyTo(scene.rgb, scene.mask == 0);
  }
  return scene;
}

SyntheticScene RenderSyntheticScene(const TriangleMesh& mesh, double diameter_mm, const SyntheticSceneOptions& options,
                                    unsigned seed) {
  RendererOptions render_options;
  auto renderer = Renderer::Create(render_options);
  renderer->AddMesh(0, mesh);
  std::mt19937 rng(seed);
  return RenderSyntheticScene(*renderer, 0, diameter_mm, options, rng);
}

}  // namespace gigapose
