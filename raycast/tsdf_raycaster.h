#pragma once
/// @file
/// Raycasting a TsdfVolume into a pinhole camera: z-depth of the first + to - zero crossing per
/// pixel, with optional normals and fused colour. Empty space is skipped with the tree: only the
/// leaves inside the camera's frustum are visited (internal nodes outside it are culled whole),
/// their projections bound each 8x8 pixel tile's depth range, and inside that range a ray crosses
/// empty space by a DDA over a dense index of those leaves and steps by the stored distance inside
/// their observed boxes.

#include <cstddef>
#include <cstdint>
#include <vector>

#include "datasets/types.h"
#include "fusion/tsdf_volume.h"

namespace vantage {

/// Options of a raycast (units in the names).
struct RaycastOptions {
    /// Voxels with weight <= this count as unobserved; < 0 takes the volume's
    /// FusionOptions::min_weight (the same surface the mesher extracts).
    float min_weight = -1.f;
    float near_m = 0.05f;  // rays start at this z-depth, m, > 0
    float far_m = 0.f;     // rays end at this z-depth, m; 0 = no limit but the map's extent
    bool normals = false;  // also compute unit normals (camera frame, facing the camera)
    bool color = false;    // also sample the colour grid (the volume must have one)
    /// Cast every coarse_spacing-th pixel of every coarse_spacing-th row first (4 at 320x180),
    /// then each grid of half the spacing, down to every 2nd pixel of every 2nd row, from the
    /// grid before it, then the rest from the 2-pixel grid. Such a pixel starts from the nearest
    /// surface the 4 grid points around it hit: it interpolates their 1/z (exact over a plane),
    /// brackets that depth within half a voxel with two trilinear samples and takes the secant,
    /// marching only when the bracket fails (edges, curvature): over the nearest surface's depths,
    /// then, past a depth edge, after a bracket of the farther surface the points saw fails, over
    /// the rest. About 4x fewer samples. Can miss a surface smaller than the coarse spacing in
    /// front of what the coarse rays see, or where all 4 of them miss. false = every ray marches
    /// from its tile's depth bound.
    bool coarse_to_fine = true;
    /// Pixels between the coarse pass's rays: 4, 8 or 16 (then every grid of half the spacing
    /// down to 2 pixels resolves from the one before it, as above). 0 = from the focal length:
    /// the largest that is at most min(fx, fy) / 64 pixels (at least 4), so that rays are about
    /// 1/64 rad apart at any resolution and what the coarse pass can miss has the same angular
    /// size: 4 pixels at fx 262 (320x180 crops of a 640x480 Kinect), 8 at fx 525 (640x480). A
    /// larger spacing than that is faster and loses more small surfaces.
    int coarse_spacing = 0;
    /// With coarse_to_fine, a remaining pixel whose surrounding points of the 2-pixel grid are all
    /// flat takes the interpolation of their 1/z instead of a bracket of its own. A point is flat
    /// when it and its 4 neighbours on the grid hit and, along the row and along the column, its
    /// depth lies within this many voxels of the 1/z interpolation of its two neighbours, or,
    /// where the fused surface's noise puts a bracketed point farther, the mean of that second
    /// difference over it and its two neighbours does (their depths at most 3 voxels apart: not
    /// at a grazing surface; a crease of up to 3 times this passes for noise). The surface is
    /// smooth there at the grid's spacing, and the interpolated pixels differ from their own
    /// brackets by about a quarter of this. Likewise a point of the 2-pixel grid between flat
    /// points of the grid before it (single-point test, 0.4 of this) is interpolated instead of
    /// bracketed. 0 = every pixel and point brackets.
    float interpolate_flat_voxels = 0.25f;
    /// Rays cross empty space on a dense index of the frustum's leaves (a 3D DDA over 8-voxel
    /// cells, one array read per cell) when it has at most this many cells; a larger frustum
    /// box (a huge map without far_m) probes the tree per leaf instead. 4 bytes per cell.
    std::size_t max_leaf_index_cells = std::size_t{1} << 22;

    /// The coarse pass's spacing for intrinsics K (coarse_spacing, or its default).
    int CoarseSpacing(const PinholeIntrinsics& K) const;

    /// @throws vantage::InvalidArgument naming the field and its value.
    void Validate() const;
};

/// What a raycast gives. Images have the camera's size.
struct RaycastImage {
    DepthImage depth;                   // z-depth, m, 0 = no surface (miss)
    cv::Mat_<cv::Vec3f> normal_in_cam;  // unit normals, (0,0,0) at misses; empty unless asked
    ColorImage color;                   // BGR8 fused colour, black at misses; empty unless asked
    std::size_t hits = 0;               // pixels with a surface
    std::size_t leaves_in_frustum = 0;  // leaves whose bounds were projected
    std::size_t tiles_empty = 0;        // 8x8 tiles no leaf projects onto (no ray cast)
    std::size_t march_steps = 0;        // samples taken along all rays
    std::size_t interpolated = 0;       // pixels interpolated between flat 2-pixel grid points
    bool leaf_index = false;            // empty space crossed on the dense leaf index
    double seconds = 0;                 // wall time
};

/// Raycaster of one volume. Holds per-call scratch buffers, so reusing one object across frames
/// allocates nothing after the first; not thread-safe on one object (Render itself is parallel).
/// Deterministic: every pixel is computed on its own, so the result does not depend on the
/// thread count.
class TsdfRaycaster {
   public:
    /// Keeps a reference: the volume must outlive the raycaster and must not be integrated into
    /// while Render runs.
    explicit TsdfRaycaster(const TsdfVolume& volume) : volume_(&volume) {}

    /// Renders the volume into camera K at world_from_cam (the camera's world pose; the volume's
    /// origin is subtracted in double precision).
    /// @throws vantage::InvalidArgument if K, the pose or the options are invalid, or colour is
    ///         asked of a volume without a colour grid.
    RaycastImage Render(const PinholeIntrinsics& K,
                        const Pose& world_from_cam,
                        const RaycastOptions& options = {});

    /// A leaf of the frustum: its buffers and the index box of its observed voxels.
    struct FrustumLeaf {
        const openvdb::FloatGrid::TreeType::LeafNodeType* leaf;
        const float* tsdf;
        const float* weight;
        openvdb::CoordBBox box;
    };

   private:
    const TsdfVolume* volume_;
    std::vector<FrustumLeaf> leaves_;          // the frustum's leaves of the current render
    std::vector<const openvdb::FloatGrid::TreeType::RootNodeType::ChildNodeType::ChildNodeType*>
        nodes_;                                          // the frustum's lowest internal nodes
    std::vector<std::vector<FrustumLeaf>> node_leaves_;  // leaves per entry of nodes_
    std::vector<std::int32_t> leaf_cells_;     // dense index into leaves_ (-1 = no leaf)
    std::vector<float> tile_near_, tile_far_;  // per-tile depth bounds of the frustum's leaves
    struct Grid {
        int spacing = 0, nu = 0, nv = 0;  // pixels between points; columns, rows
        std::vector<float> z;             // hits, m (0 = miss), row-major
        std::vector<float> inv;           // 1 / z, 1/m (0 = miss)
    };
    std::vector<Grid> grids_;                  // coarse_to_fine's grids, coarsest first
    std::vector<std::uint8_t> flat_;           // 2-pixel grid points that are flat
    std::vector<std::uint8_t> up_flat_;        // flat points of the grid before it
    std::vector<std::uint8_t> exact_;          // 2-pixel grid points not interpolated
};

/// Convenience: one raycast without keeping the raycaster.
inline RaycastImage Raycast(const TsdfVolume& volume,
                            const PinholeIntrinsics& K,
                            const Pose& world_from_cam,
                            const RaycastOptions& options = {}) {
    TsdfRaycaster caster(volume);
    return caster.Render(K, world_from_cam, options);
}

}  // namespace vantage
