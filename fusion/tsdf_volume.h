#pragma once
/// @file
/// A sparse TSDF volume on OpenVDB grids (signed distance, weight, colour), fused by projective
/// voxel updates with optional space carving. The signed-distance grid is a level set whose
/// background is +truncation, so OpenVDB's own tools apply to it.

#include <openvdb/openvdb.h>

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

#include "datasets/types.h"
#include "fusion/packed_color.h"

namespace vantage {

/// How much one observation counts, as a function of its signed distance.
enum class Weighting {
    kConstant,      // every observation in the band counts 1 (KinectFusion, vdbfusion, Open3D)
    kLinearBehind,  // 1 in front of the surface, falling linearly to 0 at -truncation behind it
};

/// Options of a TsdfVolume (units in the names).
/// What Integrate does with a frame whose new leaves would take the volume past its memory cap.
enum class LimitPolicy {
    kError,   // throw vantage::ResourceLimit before changing anything (the volume stays as it
              // was after the previous frame, ready to be meshed or saved)
    kFreeze,  // fuse the frame into the leaves that exist and allocate none: the map stops
              // growing, what it holds keeps being refined, and IntegrationStats counts the
              // leaves refused
};

struct FusionOptions {
    double voxel_size_m = 0.01;     // edge of a voxel, m, > 0
    float trunc_voxels = 4.f;       // truncation distance in voxels, [1, 32]
    Weighting weighting = Weighting::kConstant;
    float max_weight = 0.f;         // cap on the accumulated weight (forgets old observations in
                                    // scenes that change), > 0; 0 = no cap
    float depth_min_m = 0.5f;       // depths outside [min, max] are ignored, m, > 0
    float depth_max_m = 4.0f;       // m, > depth_min_m
    float min_weight = 0.f;         // voxels with weight <= this are not meshed or raycast, >= 0
    bool carve = false;             // space carving: observed voxels (weight > 0) in front of the
                                    // band are updated as free space; never allocates or
                                    // activates a voxel
    bool integrate_color = true;    // keep a colour grid
    // Memory cap (0 = none): the volume never holds more than this many allocated voxels
    // (8^3 per leaf) or bytes of leaf data (TsdfVolume::BytesPerLeaf each: 80-95% of the grids'
    // memory, the tree's internal nodes come on top). What a frame that would cross the cap
    // does: on_limit.
    std::size_t max_voxels = 0;
    std::size_t max_bytes = 0;
    LimitPolicy on_limit = LimitPolicy::kError;

    /// Truncation distance in metres.
    double trunc_m() const { return trunc_voxels * voxel_size_m; }
    /// @throws vantage::InvalidArgument naming the field, its value and the violated range.
    void Validate() const;
};

/// What one Integrate call did.
struct IntegrationStats {
    std::size_t valid_pixels = 0;       // pixels with a depth in range
    std::size_t leaves_allocated = 0;   // new 8^3 leaves this frame
    std::size_t leaves_updated = 0;     // leaves visited by the voxel update
    std::size_t voxels_updated = 0;     // voxels whose value changed (band + carved)
    std::size_t voxels_carved = 0;      // of those, free-space updates in front of the band
    std::size_t voxels_visited = 0;     // voxels projected into the image (the kernel's work)
    std::size_t leaves_refused = 0;     // band leaves not allocated under LimitPolicy::kFreeze
    double seconds = 0;                 // wall time of the call
};

/// The part of fusing one depth frame that reads neither the volume's voxels nor its topology:
/// the frame's depth bounds per image tile and the leaves its truncation band touches (about a
/// fifth of Integrate's time on the built-in scene). A pipeline in which fusion and raycast take
/// turns on one volume makes it for frame k + 1 while frame k is still being fused or raycast
/// (TsdfVolume::Prepare), so that Integrate(k + 1) starts at the leaves. Integrate's result is
/// the same with or without it. Move-only.
class PreparedDepthFrame {
   public:
    PreparedDepthFrame();
    ~PreparedDepthFrame();
    PreparedDepthFrame(PreparedDepthFrame&&) noexcept;
    PreparedDepthFrame& operator=(PreparedDepthFrame&&) noexcept;
    /// False when there was nothing to compute ahead: the volume's origin was not fixed yet.
    bool ready() const;

   private:
    friend class TsdfVolume;
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

/// Size of the volume.
struct VolumeStats {
    std::size_t leaves = 0;
    std::size_t active_voxels = 0;  // voxels with weight > 0
    std::size_t bytes = 0;          // memory of all grids
};

/// The TSDF volume. Voxel ijk has its centre at volume-frame position ijk * voxel_size
/// (OpenVDB's convention); the volume frame is the world translated by -origin(), so that float
/// kernels never see large coordinates (a scene 10 km from the world origin fuses as well as one
/// at it). Grids: tsdf (FloatGrid, GRID_LEVEL_SET, background +trunc), weight (FloatGrid,
/// background 0) and colour (ColorGrid = Int32Grid, BGR in [0, 255] packed by EncodeColor in
/// steps of kColorStep, background 0 = black; DecodeColor reads it), always with identical
/// topology: 12 bytes a voxel with colour, 8 without.
class TsdfVolume {
  public:
    /// @throws vantage::InvalidArgument if options.Validate() does.
    explicit TsdfVolume(const FusionOptions& options);
    TsdfVolume(const TsdfVolume&) = delete;
    TsdfVolume& operator=(const TsdfVolume&) = delete;
    TsdfVolume(TsdfVolume&&) = default;
    TsdfVolume& operator=(TsdfVolume&&) = default;
    /// A deep copy.
    TsdfVolume Clone() const;

    /// Fuses one depth frame; colour (optional) is sampled in its own camera, whose pose
    /// color->world_from_cam carries the depth-to-colour extrinsics. Pixels with invalid depth or
    /// depth outside [depth_min_m, depth_max_m] are ignored. Only leaves the truncation band
    /// touches are allocated; carving updates existing voxels only. Deterministic: the result
    /// does not depend on the thread count. Not thread-safe on one volume.
    /// @throws vantage::InvalidArgument if the depth size differs from frame.K, K is invalid,
    ///         the pose is not rigid, or the colour image differs from its K.
    IntegrationStats Integrate(const DepthFrame& frame, const ColorFrame* color = nullptr);

    /// Prepares frame for Integrate (see PreparedDepthFrame). Reads only the options and the
    /// origin, so it may run while other threads read the volume (a raycast) or while
    /// Integrate fuses another frame once the origin is fixed (by SetOrigin or an Integrate
    /// that succeeded). Before that the result is not ready() and Integrate does the work.
    /// @throws vantage::InvalidArgument as Integrate does for the depth frame.
    PreparedDepthFrame Prepare(const DepthFrame& frame) const;

    /// Integrate(frame, color) with frame's preparation, which is used when it was made by
    /// Prepare(frame) for this frame (the same depth buffer, left unchanged since, intrinsics
    /// and pose) at the volume's current origin, and ignored otherwise. The result, the
    /// volume and the stats are Integrate(frame, color)'s either way, bit for bit.
    IntegrationStats Integrate(const DepthFrame& frame,
                               const ColorFrame* color,
                               const PreparedDepthFrame& prepared);

    const FusionOptions& options() const { return options_; }
    /// World position of the volume frame's origin (voxel 0,0,0), m. Fixed by the first
    /// integrated frame (its camera centre, snapped to the voxel grid) unless set before.
    const Eigen::Vector3d& origin_m() const { return origin_m_; }
    /// Sets the origin. @throws vantage::InvalidArgument once a frame has been integrated.
    void SetOrigin(const Eigen::Vector3d& origin_m);
    /// volume_from_world.
    Pose VolumeFromWorld() const;

    const openvdb::FloatGrid& tsdf() const { return *tsdf_; }
    const openvdb::FloatGrid& weight() const { return *weight_; }
    /// Packed BGR (DecodeColor); nullptr when options().integrate_color is false.
    const ColorGrid* color() const { return color_.get(); }
    openvdb::FloatGrid::ConstPtr tsdf_ptr() const { return tsdf_; }
    openvdb::FloatGrid::ConstPtr weight_ptr() const { return weight_; }

    VolumeStats Stats() const;
    /// Bytes of one leaf position across the grids (tsdf, weight and, with colour, colour leaf
    /// nodes): the unit of FusionOptions::max_bytes.
    std::size_t BytesPerLeaf() const;
    /// The most leaves the memory cap allows (SIZE_MAX without a cap).
    std::size_t MaxLeaves() const;
    std::size_t frames_integrated() const { return frames_; }

    /// Writes the grids to a .vdb file with the options and origin as grid metadata. The grid
    /// transforms carry the world placement, so other OpenVDB tools see world coordinates.
    /// Written to a temporary name and renamed.
    /// @throws vantage::IoError if the file cannot be written.
    void Save(const std::string& path) const;
    /// Reads a volume written by Save. A float colour grid (Vec3s, as Save wrote before the
    /// packed ColorGrid) is converted with EncodeColor, to within kColorStep / 2.
    /// @throws vantage::IoError on a missing file or one that Save did not write.
    static TsdfVolume Load(const std::string& path);

  private:
    struct Scratch;  // per-frame buffers, kept across frames (no per-frame allocation)

    /// Whether the origin is fixed. Prepare reads it on other threads while the first Integrate
    /// sets it: set with release after origin_m_ is written, read with acquire before origin_m_
    /// is. Copyable, so that the volume stays movable.
    class OriginFlag {
       public:
        OriginFlag() = default;
        OriginFlag(const OriginFlag& o) : set_(static_cast<bool>(o)) {}
        OriginFlag& operator=(const OriginFlag& o) { return *this = static_cast<bool>(o); }
        OriginFlag& operator=(bool set) {
            set_.store(set, std::memory_order_release);
            return *this;
        }
        explicit operator bool() const { return set_.load(std::memory_order_acquire); }

       private:
        std::atomic<bool> set_{false};
    };

    IntegrationStats IntegrateWith(const DepthFrame& frame,
                                   const ColorFrame* color,
                                   const PreparedDepthFrame* prepared);

    FusionOptions options_;
    Eigen::Vector3d origin_m_ = Eigen::Vector3d::Zero();
    OriginFlag origin_set_;
    std::size_t frames_ = 0;
    openvdb::FloatGrid::Ptr tsdf_, weight_;
    ColorGrid::Ptr color_;
    std::shared_ptr<Scratch> scratch_;  // never shared: Clone and Load make their own
};

const char* ToString(Weighting w);
/// "error" / "freeze".
const char* ToString(LimitPolicy p);
/// @throws vantage::InvalidArgument on an unknown name.
LimitPolicy ParseLimitPolicy(const std::string& name);
/// @throws vantage::InvalidArgument on an unknown name.
Weighting ParseWeighting(const std::string& name);

}  // namespace vantage
