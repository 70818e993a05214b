#pragma once
/// @file
/// Off-screen rendering of triangle meshes with OSMesa (Mesa's software GL, llvmpipe): linear
/// z-depth and colour in a pinhole camera, with the raycaster's pixel-centre convention, so that
/// a mesh and the TSDF it came from give the same depth map.

#include <Eigen/Core>
#include <memory>

#include "datasets/types.h"
#include "fusion/mesh.h"

namespace vantage {

/// The OpenGL projection (column vectors, clip = P * p_cam with OpenCV camera axes: x right,
/// y down, z forward) of pinhole K with depth range [near_m, far_m]. Pixel (u, v)'s centre maps
/// to window coordinates (u + 0.5, v + 0.5) with window row v = image row v, so glReadPixels
/// returns the image top row first and no flip is needed (triangle winding flips: do not cull).
/// @throws vantage::InvalidArgument if K is invalid or not 0 < near_m < far_m.
Eigen::Matrix4f GlProjectionFromIntrinsics(const PinholeIntrinsics& K, float near_m, float far_m);

struct MeshRenderOptions {
    float near_m = 0.05f;  // near clipping plane, m, > 0
    float far_m = 50.f;    // far clipping plane, m, > near_m
    bool color = true;     // also read back colour (per-vertex colour; grey without colours)

    /// @throws vantage::InvalidArgument.
    void Validate() const;
};

struct MeshRenderImage {
    DepthImage depth;  // z-depth, m, 0 where no triangle is drawn
    ColorImage color;  // BGR8, black where no triangle is drawn; empty unless asked
    double seconds = 0;
};

/// An OSMesa context with one mesh uploaded. Render makes the context current on the calling
/// thread; one renderer must not be used from two threads at once.
class MeshRenderer {
   public:
    /// Creates a core-profile GL 3.3+ context.
    /// @throws vantage::Error if OSMesa cannot create one.
    MeshRenderer();
    ~MeshRenderer();
    MeshRenderer(const MeshRenderer&) = delete;
    MeshRenderer& operator=(const MeshRenderer&) = delete;

    /// Uploads the mesh (vertices relative to mesh.origin_m, so far-away meshes keep float
    /// precision). Replaces the previous one.
    /// @throws vantage::InvalidArgument if a triangle indexes past the vertices.
    void SetMesh(const TriangleMesh& mesh);

    /// Renders the mesh into camera K at world_from_cam.
    /// @throws vantage::InvalidArgument if K, the pose or the options are invalid.
    MeshRenderImage Render(const PinholeIntrinsics& K,
                           const Pose& world_from_cam,
                           const MeshRenderOptions& options = {});

    /// The GL_RENDERER string of the context ("llvmpipe (LLVM 15.0.6, 256 bits)").
    std::string RendererName() const;

   private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace vantage
