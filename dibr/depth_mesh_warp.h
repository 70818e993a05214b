#pragma once
/// @file
/// 3D warping through a depth mesh (reference thesis 2.2 and 4.2): the depth map becomes a grid
/// mesh, two triangles per 2x2 pixel quad (diagonal from the top-right to the bottom-left
/// corner), split wherever neighbouring depths differ by more than a threshold (200 mm in the
/// thesis), and rendered into a virtual camera with a z-buffer. One pass gives the virtual
/// depth, the virtual colour, the hole mask (pixels no triangle covers: disocclusions and the
/// parts of the view the source camera never saw) and the contour image: the pixels drawn by
/// triangles that touch the foreground side of a split, i.e. the foreground edges next to the
/// disocclusion holes, which the disocclusion step uses as its weight map.
///
/// Two back ends: a CPU rasterizer (per-quad bounding boxes, a visibility buffer of packed
/// (depth, triangle) keys resolved by atomic minimum, so the result does not depend on the
/// thread count) and OSMesa through raycast's MeshRenderer.

#include <cstdint>
#include <memory>
#include <opencv2/core.hpp>
#include <string>

#include "datasets/types.h"
#include "dibr/viewpoint.h"

namespace vantage {

/// When two neighbouring depths are on different surfaces.
enum class SplitRule {
    kAbsolute,  // |z1 - z2| > split_threshold_m (the thesis: 200 mm)
    kRelative,  // |z1 - z2| > split_relative_per_m * min(z1, z2)^2 (follows the axial noise of
                // structured-light and stereo sensors, which grows with z^2)
};

enum class WarpBackend {
    kCpu,     // the CPU rasterizer (the default: faster here, see `vantage bench dibr`)
    kOsMesa,  // OpenGL through OSMesa (llvmpipe)
};

/// "absolute" / "relative", "cpu" / "osmesa".
std::string ToString(SplitRule rule);
std::string ToString(WarpBackend backend);
/// Inverses of ToString. @throws vantage::InvalidArgument on an unknown name.
SplitRule ParseSplitRule(const std::string& name);
WarpBackend ParseWarpBackend(const std::string& name);

struct WarpOptions {
    SplitRule split_rule = SplitRule::kAbsolute;
    float split_threshold_m = 0.2f;     // kAbsolute: depth jump that splits the mesh, m, > 0
    float split_relative_per_m = 0.05f; // kRelative: jump / z^2 that splits, 1/m, > 0
    float near_m = 0.05f;  // triangles with a vertex nearer than this to the virtual camera are
                           // not drawn (the GL near plane), m, > 0
    WarpBackend backend = WarpBackend::kCpu;

    /// @throws vantage::InvalidArgument naming the field and its value.
    void Validate() const;
};

/// The rendered virtual view.
struct WarpResult {
    DepthImage depth;   // z-depth in the virtual camera, m, 0 in holes
    ColorImage color;   // BGR8, black in holes
    cv::Mat1b hole;     // 255 where no triangle covers the pixel
    cv::Mat1b contour;  // 255 where the visible triangle touches the foreground side of a split
    std::int64_t triangles = 0;        // triangles drawn
    std::int64_t split_triangles = 0;  // triangles dropped at a depth split
    std::int64_t hole_pixels = 0;
    double seconds = 0;  // wall time of Warp
};

/// Warps RGB-D images into virtual cameras. Keeps scratch buffers (and, for kOsMesa, the GL
/// context) between calls: not thread-safe on one object; Warp itself runs in parallel (TBB).
class DepthMeshWarper {
   public:
    /// @throws vantage::InvalidArgument if options.Validate() throws, vantage::Error if the
    ///         OSMesa back end cannot make a context.
    explicit DepthMeshWarper(const WarpOptions& options = {});
    ~DepthMeshWarper();
    DepthMeshWarper(const DepthMeshWarper&) = delete;
    DepthMeshWarper& operator=(const DepthMeshWarper&) = delete;

    /// Renders depth (metres in K_source, 0 = invalid: no triangle touches an invalid pixel)
    /// and its registered colour into target.K at target.source_from_virtual.
    /// @throws vantage::InvalidArgument if the image sizes differ from K_source, K_source or
    ///         target.K is invalid, or the pose is not rigid.
    WarpResult Warp(const DepthImage& depth,
                    const ColorImage& color,
                    const PinholeIntrinsics& K_source,
                    const VirtualCamera& target);

    const WarpOptions& options() const { return options_; }

   private:
    struct Impl;
    const WarpOptions options_;
    std::unique_ptr<Impl> impl_;
};

/// Pixels of depth (K_source) on the near side of a split: a valid pixel whose 8-neighbour is
/// valid and farther by more than the split threshold. 255 = foreground edge. Used by the warper
/// for the contour image; exposed for tests.
cv::Mat1b ForegroundSplitEdges(const DepthImage& depth, const WarpOptions& options);

}  // namespace vantage
