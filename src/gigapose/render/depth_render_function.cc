#include "gigapose/render/depth_render_function.h"

#include <memory>

#include "gigapose/render/renderer.h"

namespace gigapose {

DepthRenderFunction MakeDepthRenderFunction(MeshLookup meshes) {
  auto renderer = std::make_shared<std::unique_ptr<Renderer>>();
  return [meshes = std::move(meshes), renderer](int obj_id, const Eigen::Matrix3d& R, const Eigen::Vector3d& t,
                                                const Eigen::Matrix3d& K, int width, int height) {
    if (!*renderer) *renderer = Renderer::Create(RendererOptions());
    if (!(*renderer)->HasMesh(obj_id)) (*renderer)->AddMesh(obj_id, meshes(obj_id));
    RenderRequest request;
    request.instance_masks = false;
    return (*renderer)
        ->Render({RenderInstance{obj_id, Rigid3d(R, t)}}, CameraIntrinsics::FromK(K, width, height), request)
        .depth;
  };
}

}  // namespace gigapose
