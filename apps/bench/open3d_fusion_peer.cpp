// open3d_fusion_peer: the Open3D 0.16 peer of `vantage bench fusion`.
//
// Fuses a dataset with Open3D's TSDF integration and writes DIR/mesh.ply and DIR/summary.json in
// the layout of `vantage reconstruct`, so that scripts/bench-fusion.sh can put both engines in one
// table. Frames come from vantage's own readers (metres, 0 = invalid, world_from_cam poses), so
// both engines fuse identical depth; only the conversion into Open3D's image types differs, and
// it is timed apart from integration.
//
// Engines:
//   legacy  open3d::pipelines::integration::ScalableTSDFVolume (48-byte voxels, 16^3 units,
//           OpenMP parallel region per unit). Samples the depth pixel nearest to the projection.
//   tensor  open3d::t::geometry::VoxelBlockGrid on the CPU (tsdf Float32, weight and colour
//           UInt16). Samples pixel (int)u, a half-pixel bias; places voxel i at i * voxel_size.
//
// Exit codes: 0 success, 1 data error, 2 usage error.
#include <sys/resource.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <open3d/Open3DConfig.h>
#include <open3d/core/EigenConverter.h>
#include <open3d/core/Tensor.h>
#include <open3d/core/hashmap/HashMap.h>
#include <open3d/geometry/Image.h>
#include <open3d/geometry/RGBDImage.h>
#include <open3d/geometry/TriangleMesh.h>
#include <open3d/io/TriangleMeshIO.h>
#include <open3d/pipelines/integration/ScalableTSDFVolume.h>
#include <open3d/pipelines/integration/UniformTSDFVolume.h>
#include <open3d/t/geometry/Image.h>
#include <open3d/t/geometry/TriangleMesh.h>
#include <open3d/t/geometry/VoxelBlockGrid.h>
#include <open3d/utility/Logging.h>
#include <open3d/utility/Parallel.h>
#include <opencv2/imgproc.hpp>

#include "apps/intrinsics_json.h"
#include "datasets/image_io.h"
#include "datasets/readers.h"

namespace {

namespace o3d = open3d;
using Clock = std::chrono::steady_clock;

enum class EngineKind { kLegacy, kTensor };

/// Peak resident set size of this process so far, bytes (Linux reports KiB).
std::int64_t PeakRssBytes() {
    rusage usage{};
    getrusage(RUSAGE_SELF, &usage);
    return static_cast<std::int64_t>(usage.ru_maxrss) * 1024;
}

double MillisecondsSince(Clock::time_point start) {
    return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

/// Everything the command line sets.
struct PeerArgs {
    std::string dataset;
    vantage::ReaderOptions reader;
    std::string out_dir;
    EngineKind engine = EngineKind::kLegacy;
    double voxel_size_m = 0.01;    // voxel edge, metres, > 0
    double trunc_voxels = 4.0;     // truncation distance in voxels, > 0
    int max_frames = 0;            // depth frames fused at most, >= 0 (0 = all)
    int stride = 1;                // fuse every stride-th depth frame, >= 1
    double depth_min_m = 0.5;      // nearer depth is dropped, metres, >= 0
    double depth_max_m = 4.0;      // farther depth is dropped, metres, > depth_min_m
    double max_dt_s = 0.02;        // depth-colour association window, seconds, > 0
    bool color = true;             // integrate colour (false: Open3D's NoColor / depth only)
    int warmup_frames = 3;         // first frames left out of the timing statistics, >= 0
    int block_resolution = 16;     // voxels per unit/block edge (Open3D's default 16), > 0
    int depth_sampling_stride = 4; // legacy: pixel stride when finding touched units, > 0
    int block_count = 10000;       // tensor: initial hash-map capacity in blocks, > 0
    double weight_threshold = 0;   // tensor: a vertex needs weight > this; 0 = legacy's rule
    std::string raycast_poses;     // tensor: JSON of camera and poses to raycast after fusion
    int raycast_repeats = 3;       // raycasts per pose (the median is kept), > 0
    bool mesh = true;              // extract and write the mesh

    double sdf_trunc_m() const { return trunc_voxels * voxel_size_m; }

    void Validate() const {
        VANTAGE_CHECK_ARG(voxel_size_m > 0, "--voxel-size = " << voxel_size_m << ", need > 0");
        VANTAGE_CHECK_ARG(trunc_voxels > 0, "--trunc-voxels = " << trunc_voxels << ", need > 0");
        VANTAGE_CHECK_ARG(max_frames >= 0, "--max-frames = " << max_frames << ", need >= 0");
        VANTAGE_CHECK_ARG(stride >= 1, "--stride = " << stride << ", need >= 1");
        VANTAGE_CHECK_ARG(depth_min_m >= 0, "--depth-min = " << depth_min_m << ", need >= 0");
        VANTAGE_CHECK_ARG(depth_max_m > depth_min_m, "--depth-max = " << depth_max_m
                                                         << ", need > --depth-min = "
                                                         << depth_min_m);
        VANTAGE_CHECK_ARG(max_dt_s > 0, "--max-dt = " << max_dt_s << ", need > 0");
        VANTAGE_CHECK_ARG(warmup_frames >= 0, "--warmup = " << warmup_frames << ", need >= 0");
        VANTAGE_CHECK_ARG(block_resolution > 0,
                          "--block-resolution = " << block_resolution << ", need > 0");
        VANTAGE_CHECK_ARG(depth_sampling_stride > 0, "--depth-sampling-stride = "
                                                         << depth_sampling_stride
                                                         << ", need > 0");
        VANTAGE_CHECK_ARG(block_count > 0, "--block-count = " << block_count << ", need > 0");
        VANTAGE_CHECK_ARG(weight_threshold >= 0,
                          "--weight-threshold = " << weight_threshold << ", need >= 0");
        VANTAGE_CHECK_ARG(raycast_repeats > 0,
                          "--raycast-repeats = " << raycast_repeats << ", need > 0");
        VANTAGE_CHECK_ARG(raycast_poses.empty() || engine == EngineKind::kTensor,
                          "--raycast needs --engine tensor (ScalableTSDFVolume has no raycast)");
    }
};

/// One frame in vantage's terms, after depth-range filtering.
struct PeerFrame {
    const vantage::DepthImage* depth_m = nullptr;  // metres, 0 = invalid, in [min, max)
    const cv::Mat3b* rgb = nullptr;                // RGB8 at the depth size; nullptr = no colour
    vantage::PinholeIntrinsics K;                  // depth camera
    Eigen::Matrix4d cam_from_world = Eigen::Matrix4d::Identity();
};

/// An Open3D volume behind a per-frame interface (STYLE 3: virtual calls per frame only).
class PeerVolume {
 public:
    virtual ~PeerVolume() = default;
    /// Converts the frame into the engine's own types; not part of the integration timing.
    virtual void Prepare(const PeerFrame& frame) = 0;
    /// Integrates the prepared frame: the timed call.
    virtual void Integrate() = 0;
    /// Untimed housekeeping between the last frame and mesh extraction.
    virtual void FinishIntegration() {}
    /// Runs marching cubes: the timed mesh extraction.
    virtual void ExtractMesh() = 0;
    /// The extracted mesh as a legacy TriangleMesh (any conversion is not timed).
    virtual std::shared_ptr<o3d::geometry::TriangleMesh> TakeMesh() = 0;
    /// z-depth (m, 0 = miss) of the fused surface in camera K at cam_from_world; *ms is the
    /// time of the raycast call alone. Only the tensor engine has one (Validate rejects others).
    virtual vantage::DepthImage RayCast(const vantage::PinholeIntrinsics& K,
                                        const Eigen::Matrix4d& cam_from_world,
                                        double* ms) = 0;
    /// Engine facts for the summary (class, allocated units, bytes per voxel). Non-const:
    /// VoxelBlockGrid::GetHashMap is.
    virtual nlohmann::json Facts() = 0;
};

/// open3d::pipelines::integration::ScalableTSDFVolume, the usual Open3D TSDF pipeline.
class LegacyVolume final : public PeerVolume {
 public:
    explicit LegacyVolume(const PeerArgs& args)
        : args_(args),
          volume_(args.voxel_size_m,
                  args.sdf_trunc_m(),
                  args.color ? o3d::pipelines::integration::TSDFVolumeColorType::RGB8
                             : o3d::pipelines::integration::TSDFVolumeColorType::NoColor,
                  args.block_resolution,
                  args.depth_sampling_stride) {}

    void Prepare(const PeerFrame& frame) override {
        const vantage::PinholeIntrinsics& K = frame.K;
        intrinsic_.SetIntrinsics(K.width, K.height, K.fx, K.fy, K.cx, K.cy);
        extrinsic_ = frame.cam_from_world;
        if (depth_.width_ != K.width || depth_.height_ != K.height) {
            depth_.Prepare(K.width, K.height, 1, 4);
            color_.Prepare(K.width, K.height, 3, 1);
            std::fill(color_.data_.begin(), color_.data_.end(), 0);
        }
        for (int v = 0; v < K.height; ++v) {
            const float* src = frame.depth_m->ptr<float>(v);
            std::copy(src, src + K.width, depth_.PointerAt<float>(0, v));
        }
        if (frame.rgb != nullptr) {
            for (int v = 0; v < K.height; ++v) {
                const auto* src = frame.rgb->ptr<std::uint8_t>(v);
                std::copy(src, src + 3 * K.width, color_.PointerAt<std::uint8_t>(0, v, 0));
            }
        }
        // The standard Open3D path: float metres with depth_scale 1; depth >= depth_trunc -> 0.
        // A colour image of the depth size is required even for NoColor volumes.
        rgbd_ = o3d::geometry::RGBDImage::CreateFromColorAndDepth(
                color_, depth_, 1.0, args_.depth_max_m, /*convert_rgb_to_intensity=*/false);
    }

    void Integrate() override { volume_.Integrate(*rgbd_, intrinsic_, extrinsic_); }

    void ExtractMesh() override { mesh_ = volume_.ExtractTriangleMesh(); }

    std::shared_ptr<o3d::geometry::TriangleMesh> TakeMesh() override { return std::move(mesh_); }

    vantage::DepthImage RayCast(const vantage::PinholeIntrinsics&, const Eigen::Matrix4d&,
                                double*) override {
        throw vantage::InvalidArgument("ScalableTSDFVolume has no raycast");
    }

    nlohmann::json Facts() override {
        const auto units = static_cast<std::int64_t>(volume_.volume_units_.size());
        const std::int64_t voxels_per_unit = static_cast<std::int64_t>(args_.block_resolution) *
                                             args_.block_resolution * args_.block_resolution;
        return {{"class", "open3d::pipelines::integration::ScalableTSDFVolume"},
                {"color_type", args_.color ? "RGB8" : "NoColor"},
                {"volume_unit_resolution", args_.block_resolution},
                {"depth_sampling_stride", args_.depth_sampling_stride},
                {"units", units},
                {"voxels", units * voxels_per_unit},
                {"bytes_per_voxel", sizeof(o3d::geometry::TSDFVoxel)}};
    }

 private:
    const PeerArgs args_;
    o3d::pipelines::integration::ScalableTSDFVolume volume_;
    o3d::geometry::Image depth_, color_;  // reused across frames
    std::shared_ptr<o3d::geometry::RGBDImage> rgbd_;
    o3d::camera::PinholeCameraIntrinsic intrinsic_;
    Eigen::Matrix4d extrinsic_ = Eigen::Matrix4d::Identity();
    std::shared_ptr<o3d::geometry::TriangleMesh> mesh_;
};

/// open3d::t::geometry::VoxelBlockGrid on the CPU, configured as in Open3D's own tensor
/// reconstruction pipeline (tsdf Float32, weight and colour UInt16).
class TensorVolume final : public PeerVolume {
 public:
    explicit TensorVolume(const PeerArgs& args) : args_(args) {
        namespace core = o3d::core;
        names_ = {"tsdf", "weight"};
        dtypes_ = {core::Float32, core::UInt16};
        channels_ = {{1}, {1}};
        if (args.color) {
            names_.push_back("color");
            dtypes_.push_back(core::UInt16);
            channels_.push_back({3});
        }
        grid_ = MakeGridWithDummy(args.block_count);
    }

    void Prepare(const PeerFrame& frame) override {
        namespace core = o3d::core;
        const vantage::PinholeIntrinsics& K = frame.K;
        const std::int64_t h = K.height, w = K.width;
        if (depth_.NumElements() != h * w) {
            depth_ = core::Tensor({h, w, 1}, core::Float32, cpu_);
            color_ = core::Tensor::Zeros({h, w, 3}, core::Float32, cpu_);
        }
        float* depth = depth_.GetDataPtr<float>();
        for (int v = 0; v < K.height; ++v) {
            const float* src = frame.depth_m->ptr<float>(v);
            std::copy(src, src + K.width, depth + v * w);
        }
        if (frame.rgb != nullptr) {
            // Float32 depth needs Float32 colour in [0, 1] (Open3D scales it by 255 itself).
            float* color = color_.GetDataPtr<float>();
            for (int v = 0; v < K.height; ++v) {
                const auto* src = frame.rgb->ptr<std::uint8_t>(v);
                for (int i = 0; i < 3 * K.width; ++i) color[v * 3 * w + i] = src[i] / 255.f;
            }
        }
        intrinsic_ = core::Tensor(std::vector<double>{K.fx, 0, K.cx, 0, K.fy, K.cy, 0, 0, 1},
                                  {3, 3}, core::Float64, cpu_);
        extrinsic_ = core::eigen_converter::EigenMatrixToTensor(frame.cam_from_world);
    }

    void Integrate() override {
        const o3d::t::geometry::Image depth(depth_);
        const auto trunc = static_cast<float>(args_.trunc_voxels);
        const auto depth_max = static_cast<float>(args_.depth_max_m);
        const o3d::core::Tensor blocks = grid_.GetUniqueBlockCoordinates(
                depth, intrinsic_, extrinsic_, 1.0f, depth_max, trunc);
        if (args_.color) {
            grid_.Integrate(blocks, depth, o3d::t::geometry::Image(color_), intrinsic_,
                            extrinsic_, 1.0f, depth_max, trunc);
        } else {
            grid_.Integrate(blocks, depth, intrinsic_, extrinsic_, 1.0f, depth_max, trunc);
        }
    }

    void FinishIntegration() override {
        // Growing the hash map re-inserts every block in arbitrary slots, so a real block may
        // now own slot 0: copy the blocks into a fresh grid whose slot 0 is the dummy again.
        slot0_was_dummy_ = Slot0HoldsDummy();
        if (slot0_was_dummy_) return;
        namespace core = o3d::core;
        const auto start = Clock::now();
        core::HashMap old_hash = grid_.GetHashMap();
        const core::Tensor slots = old_hash.GetActiveIndices().To(core::Int64);
        const core::Tensor keys = old_hash.GetKeyTensor().IndexGet({slots});
        std::vector<core::Tensor> values;
        for (const std::string& name : names_) {
            values.push_back(grid_.GetAttribute(name).IndexGet({slots}));
        }
        grid_ = MakeGridWithDummy(old_hash.GetCapacity());
        grid_.GetHashMap().Insert(keys, values);  // the old dummy is a duplicate: skipped
        repack_seconds_ = MillisecondsSince(start) / 1e3;
    }

    void ExtractMesh() override {
        mesh_ = grid_.ExtractTriangleMesh(static_cast<float>(args_.weight_threshold));
    }

    std::shared_ptr<o3d::geometry::TriangleMesh> TakeMesh() override {
        return std::make_shared<o3d::geometry::TriangleMesh>(mesh_.ToLegacy());
    }

    /// VoxelBlockGrid::RayCast over every block but the dummy (its range map culls what is out
    /// of view), at the fusion's truncation and weight threshold.
    vantage::DepthImage RayCast(const vantage::PinholeIntrinsics& K,
                                const Eigen::Matrix4d& cam_from_world,
                                double* ms) override {
        namespace core = o3d::core;
        if (raycast_blocks_.NumElements() == 0) raycast_blocks_ = RealBlockCoordinates();
        const core::Tensor intrinsic(std::vector<double>{K.fx, 0, K.cx, 0, K.fy, K.cy, 0, 0, 1},
                                     {3, 3}, core::Float64, cpu_);
        const core::Tensor extrinsic = core::eigen_converter::EigenMatrixToTensor(cam_from_world);
        const auto t0 = Clock::now();
        const auto result =
                grid_.RayCast(raycast_blocks_, intrinsic, extrinsic, K.width, K.height, {"depth"},
                              1.0f, static_cast<float>(args_.depth_min_m),
                              static_cast<float>(args_.depth_max_m),
                              static_cast<float>(args_.weight_threshold),
                              static_cast<float>(args_.trunc_voxels));
        *ms = MillisecondsSince(t0);
        const core::Tensor d = result.at("depth").To(core::Float32).Contiguous();
        const float* src = d.GetDataPtr<float>();
        vantage::DepthImage out(K.height, K.width);
        for (int v = 0; v < out.rows; ++v) {
            for (int u = 0; u < out.cols; ++u) {
                const float z = src[static_cast<std::size_t>(v) * K.width + u];
                out(v, u) = std::isfinite(z) && z > 0.f ? z : 0.f;
            }
        }
        return out;
    }

    nlohmann::json Facts() override {
        const std::int64_t capacity = grid_.GetHashMap().GetCapacity();
        const std::int64_t bytes_per_voxel = args_.color ? 4 + 2 + 6 : 4 + 2;
        return {{"class", "open3d::t::geometry::VoxelBlockGrid"},
                {"device", "CPU:0"},
                {"attributes", args_.color ? "tsdf Float32, weight UInt16, color UInt16 x3"
                                           : "tsdf Float32, weight UInt16"},
                {"block_resolution", args_.block_resolution},
                {"blocks_active", grid_.GetHashMap().Size() - 1},  // minus the dummy
                {"blocks_capacity", capacity},
                {"bytes_per_voxel", bytes_per_voxel},
                {"weight_threshold", args_.weight_threshold},
                {"issue_7535_slot0_was_dummy", slot0_was_dummy_},
                {"issue_7535_repack_seconds", repack_seconds_}};
    }

 private:
    /// A grid of the given capacity whose buffer slot 0 holds an empty block far from any data.
    /// Open3D issue 7535: marching cubes asserts (Debian keeps asserts on) when a vertex sits on
    /// voxel 0 of the block in slot 0; a weight-0 block never yields a vertex.
    o3d::t::geometry::VoxelBlockGrid MakeGridWithDummy(std::int64_t capacity) const {
        namespace core = o3d::core;
        o3d::t::geometry::VoxelBlockGrid grid(names_, dtypes_, channels_,
                                              static_cast<float>(args_.voxel_size_m),
                                              args_.block_resolution, capacity, cpu_);
        core::HashMap hash = grid.GetHashMap();  // a handle on the grid's storage
        const core::Tensor key(std::vector<int>{kFarBlock, kFarBlock, kFarBlock}, {1, 3},
                               core::Int32, cpu_);
        std::vector<core::Tensor> zeros;
        for (const std::string& name : names_) {
            core::SizeVector shape = grid.GetAttribute(name).GetShape();
            shape[0] = 1;
            zeros.push_back(core::Tensor::Zeros(shape, grid.GetAttribute(name).GetDtype(), cpu_));
        }
        const auto inserted = hash.Insert(key, zeros);
        const auto slot = inserted.first.To(core::Int64).Item<std::int64_t>();
        if (slot != 0) {
            throw std::runtime_error("Open3D gave the first block of an empty grid slot " +
                                     std::to_string(slot) + ", not 0 (issue-7535 workaround)");
        }
        return grid;
    }

    /// False when a real block holds buffer slot 0 (after the hash map grew).
    bool Slot0HoldsDummy() {
        namespace core = o3d::core;
        const core::HashMap hash = grid_.GetHashMap();
        const core::Tensor active = hash.GetActiveIndices().To(core::Int64).Contiguous();
        const std::int64_t* slots = active.GetDataPtr<std::int64_t>();
        const std::int64_t n = active.NumElements();
        if (std::find(slots, slots + n, std::int64_t{0}) == slots + n) return true;  // free
        const core::Tensor key0 = hash.GetKeyTensor()[0].To(core::Int64).Contiguous();
        const std::int64_t* k = key0.GetDataPtr<std::int64_t>();
        return k[0] == kFarBlock && k[1] == kFarBlock && k[2] == kFarBlock;
    }

    /// Coordinates (N x 3 Int32) of every block but the dummy.
    o3d::core::Tensor RealBlockCoordinates() {
        namespace core = o3d::core;
        const core::HashMap hash = grid_.GetHashMap();
        const core::Tensor active = hash.GetActiveIndices().To(core::Int64);
        const core::Tensor keys =
                hash.GetKeyTensor().IndexGet({active}).To(core::Int32).Contiguous();
        const std::int64_t n = keys.GetShape(0);
        const int* k = keys.GetDataPtr<int>();
        std::vector<int> kept;
        for (std::int64_t i = 0; i < n; ++i) {
            if (k[3 * i] == kFarBlock && k[3 * i + 1] == kFarBlock && k[3 * i + 2] == kFarBlock)
                continue;
            kept.insert(kept.end(), k + 3 * i, k + 3 * i + 3);
        }
        return core::Tensor(kept, {static_cast<std::int64_t>(kept.size() / 3), 3}, core::Int32,
                            cpu_);
    }

    // Block coordinate of the dummy: far from any data, and x block_resolution (16) voxels
    // = 2^20 stays exact in float.
    static constexpr int kFarBlock = -(1 << 16);

    const PeerArgs args_;
    const o3d::core::Device cpu_{"CPU:0"};
    std::vector<std::string> names_;
    std::vector<o3d::core::Dtype> dtypes_;
    std::vector<o3d::core::SizeVector> channels_;
    o3d::t::geometry::VoxelBlockGrid grid_;
    o3d::core::Tensor depth_, color_, intrinsic_, extrinsic_;
    o3d::t::geometry::TriangleMesh mesh_;
    o3d::core::Tensor raycast_blocks_;  // every real block, gathered at the first raycast
    bool slot0_was_dummy_ = true;       // at the end of integration
    double repack_seconds_ = 0;
};

/// Percentile q in [0, 1] of sorted values, linear between order statistics (numpy's default).
double Percentile(const std::vector<double>& sorted, double q) {
    if (sorted.empty()) return 0;
    const double pos = q * static_cast<double>(sorted.size() - 1);
    const auto lo = static_cast<std::size_t>(std::floor(pos));
    const std::size_t hi = std::min(lo + 1, sorted.size() - 1);
    return sorted[lo] + (pos - static_cast<double>(lo)) * (sorted[hi] - sorted[lo]);
}

/// median, p90, mean, min, max of per-frame times with the first `warmup` frames dropped (all
/// frames are kept when there are no more than `warmup`).
nlohmann::json TimingStats(const std::vector<double>& ms, int warmup) {
    const std::size_t drop =
            ms.size() > static_cast<std::size_t>(warmup) ? static_cast<std::size_t>(warmup) : 0;
    std::vector<double> v(ms.begin() + static_cast<std::ptrdiff_t>(drop), ms.end());
    std::sort(v.begin(), v.end());
    double sum = 0;
    for (double x : v) sum += x;
    return {{"median", Percentile(v, 0.5)},
            {"p90", Percentile(v, 0.9)},
            {"mean", v.empty() ? 0.0 : sum / static_cast<double>(v.size())},
            {"min", v.empty() ? 0.0 : v.front()},
            {"max", v.empty() ? 0.0 : v.back()},
            {"frames", v.size()},
            {"warmup_frames_dropped", drop}};
}

nlohmann::json EnvOrNull(const char* name) {
    const char* value = std::getenv(name);
    return value != nullptr ? nlohmann::json(value) : nlohmann::json(nullptr);
}

std::string Lower(std::string s) {
    std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
    return s;
}

/// depth_m with values outside [depth_min, depth_max) set to 0, into out (reused buffer).
void FilterDepthRange(const vantage::DepthImage& depth_m,
                      double depth_min,
                      double depth_max,
                      vantage::DepthImage* out) {
    out->create(depth_m.rows, depth_m.cols);
    const auto lo = static_cast<float>(depth_min), hi = static_cast<float>(depth_max);
    for (int v = 0; v < depth_m.rows; ++v) {
        const float* src = depth_m[v];
        float* dst = (*out)[v];
        for (int u = 0; u < depth_m.cols; ++u) {
            const float d = src[u];
            dst[u] = (vantage::IsValidDepth(d) && d >= lo && d < hi) ? d : 0.f;
        }
    }
}

/// Raycasts the fused volume at the poses of args.raycast_poses, a JSON object {"width",
/// "height", "fx", "fy", "cx", "cy", "world_from_cam": [[16 numbers, row-major], ...]}, each
/// args.raycast_repeats times; writes DIR/raycast/<k>.tiff (float metres, 0 = miss) and returns
/// {"ms_per_pose": medians, "repeats", "poses", "size"}.
nlohmann::json RunRaycasts(const PeerArgs& args, PeerVolume* volume) {
    std::ifstream in(args.raycast_poses);
    if (!in) throw vantage::IoError(args.raycast_poses, "cannot open the raycast poses");
    nlohmann::json spec;
    try {
        spec = nlohmann::json::parse(in);
    } catch (const nlohmann::json::exception& e) {
        throw vantage::IoError(args.raycast_poses, std::string("not JSON: ") + e.what());
    }
    const vantage::PinholeIntrinsics K = vantage::apps::IntrinsicsFromJson(spec);
    K.Validate();
    namespace fs = std::filesystem;
    const fs::path dir = fs::path(args.out_dir) / "raycast";
    fs::create_directories(dir);
    std::vector<double> ms_per_pose;
    for (const auto& m : spec.at("world_from_cam")) {
        const std::vector<double> a = m.get<std::vector<double>>();
        VANTAGE_CHECK_ARG(a.size() == 16, "raycast pose with " << a.size() << " numbers, need 16");
        Eigen::Matrix4d world_from_cam;
        for (int r = 0; r < 4; ++r) {
            for (int c = 0; c < 4; ++c) world_from_cam(r, c) = a[4 * r + c];
        }
        const Eigen::Matrix4d cam_from_world = world_from_cam.inverse();
        std::vector<double> ms;
        vantage::DepthImage depth;
        for (int r = 0; r < args.raycast_repeats; ++r) {
            double t = 0;
            depth = volume->RayCast(K, cam_from_world, &t);
            ms.push_back(t);
        }
        std::sort(ms.begin(), ms.end());
        ms_per_pose.push_back(Percentile(ms, 0.5));
        vantage::WriteDepthTiff(
                (dir / (std::to_string(ms_per_pose.size() - 1) + ".tiff")).string(), depth);
    }
    return {{"ms_per_pose", ms_per_pose},
            {"repeats", args.raycast_repeats},
            {"poses", ms_per_pose.size()},
            {"size", {K.width, K.height}},
            {"folder", dir.string()}};
}

nlohmann::json RunPeer(const PeerArgs& args) {
    args.Validate();
    const std::int64_t rss_at_start = PeakRssBytes();
    const vantage::Sequence seq = vantage::OpenSequence(args.dataset, args.reader);
    namespace fs = std::filesystem;
    fs::create_directories(args.out_dir);

    std::vector<std::string> notes = seq.notes;
    const bool registered = seq.color_K == seq.depth_K &&
                            seq.color_from_depth.matrix().isApprox(Eigen::Matrix4d::Identity());
    if (args.color && !registered) {
        notes.push_back("colour is not registered to depth; Open3D assumes it is: colour is resized "
                        "to the depth size without reprojection (mesh colours approximate)");
    }

    // Depth index -> colour index, by nearest timestamp (TUM associate.py).
    std::map<std::size_t, std::size_t> color_of;
    if (args.color) {
        const auto window_ns =
                static_cast<vantage::Timestamp>(std::llround(args.max_dt_s * 1e9));
        for (const vantage::Association& a : seq.AssociateDepthToColor(window_ns)) {
            color_of[a.first] = a.second;
        }
    }

    std::unique_ptr<PeerVolume> volume;
    if (args.engine == EngineKind::kLegacy) {
        volume = std::make_unique<LegacyVolume>(args);
    } else {
        volume = std::make_unique<TensorVolume>(args);
    }

    std::vector<double> load_ms, prepare_ms, integrate_ms;
    int considered = 0, dropped_no_pose = 0, with_color = 0;
    vantage::DepthImage depth;
    cv::Mat3b rgb;
    for (std::size_t i = 0; i < seq.depth.size(); i += static_cast<std::size_t>(args.stride)) {
        if (args.max_frames > 0 && static_cast<int>(integrate_ms.size()) >= args.max_frames) break;
        ++considered;
        const auto t_load = Clock::now();
        const std::optional<vantage::DepthFrame> frame = seq.LoadDepthFrame(i);
        if (!frame) {
            ++dropped_no_pose;
            continue;
        }
        PeerFrame peer;
        peer.K = frame->K;
        peer.cam_from_world = frame->world_from_cam.inverse().matrix();  // Open3D's extrinsic
        FilterDepthRange(frame->depth, args.depth_min_m, args.depth_max_m, &depth);
        peer.depth_m = &depth;
        if (args.color) {
            const auto it = color_of.find(i);
            if (it != color_of.end()) {
                const vantage::ColorImage bgr = seq.ReadColor(it->second);
                if (bgr.cols != frame->K.width || bgr.rows != frame->K.height) {
                    cv::Mat resized;
                    cv::resize(bgr, resized, cv::Size(frame->K.width, frame->K.height), 0, 0,
                               cv::INTER_LINEAR);
                    cv::cvtColor(resized, rgb, cv::COLOR_BGR2RGB);
                } else {
                    cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
                }
                peer.rgb = &rgb;
                ++with_color;
            } else {  // no colour frame within --max-dt: fused with black
                rgb.create(frame->K.height, frame->K.width);
                rgb.setTo(cv::Vec3b(0, 0, 0));
                peer.rgb = &rgb;
            }
        }
        load_ms.push_back(MillisecondsSince(t_load));

        const auto t_prepare = Clock::now();
        volume->Prepare(peer);
        prepare_ms.push_back(MillisecondsSince(t_prepare));

        const auto t_integrate = Clock::now();
        volume->Integrate();
        integrate_ms.push_back(MillisecondsSince(t_integrate));
    }
    const std::int64_t rss_after_integrate = PeakRssBytes();
    volume->FinishIntegration();

    const nlohmann::json raycast = args.raycast_poses.empty()
                                           ? nlohmann::json(nullptr)
                                           : RunRaycasts(args, volume.get());

    double mesh_seconds = 0;
    std::shared_ptr<o3d::geometry::TriangleMesh> mesh;
    const std::string mesh_path = (fs::path(args.out_dir) / "mesh.ply").string();
    const std::string summary_path = (fs::path(args.out_dir) / "summary.json").string();
    if (args.mesh) {
        const auto t_mesh = Clock::now();
        volume->ExtractMesh();
        mesh_seconds = MillisecondsSince(t_mesh) / 1e3;
        mesh = volume->TakeMesh();
        if (!o3d::io::WriteTriangleMesh(mesh_path, *mesh, /*write_ascii=*/false,
                                        /*compressed=*/false,
                                        /*write_vertex_normals=*/mesh->HasVertexNormals(),
                                        /*write_vertex_colors=*/mesh->HasVertexColors(),
                                        /*write_triangle_uvs=*/false)) {
            throw vantage::IoError(mesh_path, "Open3D could not write the mesh");
        }
    }

    double integrate_total_ms = 0;
    for (double x : integrate_ms) integrate_total_ms += x;
    const char* wait_policy = std::getenv("OMP_WAIT_POLICY");
    const bool passive = wait_policy != nullptr && Lower(wait_policy) == "passive";
    if (!passive) {
        notes.push_back("OMP_WAIT_POLICY is not passive: OpenMP spin-waits distort the timings");
    }

    nlohmann::json j;
    j["tool"] = "open3d_fusion_peer";
    j["engine"] = args.engine == EngineKind::kLegacy ? "open3d-legacy" : "open3d-tensor";
    j["open3d_version"] = OPEN3D_VERSION;
    j["compiler"] = __VERSION__;
#ifdef NDEBUG
    j["assertions"] = false;
#else
    j["assertions"] = true;
#endif
    j["dataset"] = args.dataset;
    j["format"] = seq.format;
    j["depth_size"] = {seq.depth_K.width, seq.depth_K.height};
    j["options"] = {{"voxel_size_m", args.voxel_size_m},
                    {"trunc_voxels", args.trunc_voxels},
                    {"sdf_trunc_m", args.sdf_trunc_m()},
                    {"max_frames", args.max_frames},
                    {"stride", args.stride},
                    {"depth_min_m", args.depth_min_m},
                    {"depth_max_m", args.depth_max_m},
                    {"color", args.color},
                    {"max_dt_s", args.max_dt_s},
                    {"warmup_frames", args.warmup_frames},
                    {"block_resolution", args.block_resolution},
                    {"depth_sampling_stride", args.depth_sampling_stride},
                    {"block_count", args.block_count},
                    {"weight_threshold", args.weight_threshold},
                    {"format", vantage::ToString(args.reader.format)}};
    j["volume"] = volume->Facts();
    j["frames_considered"] = considered;
    j["frames_fused"] = integrate_ms.size();
    j["frames_dropped_no_pose"] = dropped_no_pose;
    j["frames_with_color"] = with_color;
    j["integrate_ms"] = TimingStats(integrate_ms, args.warmup_frames);
    j["integrate_ms_per_frame"] = integrate_ms;
    j["prepare_ms"] = TimingStats(prepare_ms, args.warmup_frames);
    j["load_ms"] = TimingStats(load_ms, args.warmup_frames);
    j["integrate_seconds_total"] = integrate_total_ms / 1e3;
    j["mesh_seconds"] = mesh_seconds;
    j["mesh"] = mesh ? nlohmann::json{{"vertices", mesh->vertices_.size()},
                                      {"triangles", mesh->triangles_.size()}}
                     : nlohmann::json(nullptr);
    j["raycast"] = raycast;
    j["outputs"] = {{"mesh", mesh ? nlohmann::json(mesh_path) : nlohmann::json(nullptr)},
                    {"summary", summary_path}};
    j["peak_rss_bytes"] = PeakRssBytes();
    j["peak_rss_bytes_after_integrate"] = rss_after_integrate;
    j["rss_bytes_at_start"] = rss_at_start;
    j["threads"] = o3d::utility::EstimateMaxThreads();
    j["omp_num_threads"] = EnvOrNull("OMP_NUM_THREADS");
    j["omp_wait_policy"] = EnvOrNull("OMP_WAIT_POLICY");
    j["notes"] = notes;
    vantage::WriteTextFileAtomic(summary_path, j.dump(2) + "\n");
    return j;
}

}  // namespace

int main(int argc, char** argv) {
    CLI::App app{"open3d_fusion_peer: fuse a dataset with Open3D 0.16 (the peer of vantage's "
                 "fusion benchmark); writes DIR/mesh.ply and DIR/summary.json"};
    PeerArgs args;
    std::string format = "auto";
    std::string engine = "legacy";
    bool no_color = false;
    app.add_option("DATASET", args.dataset, "Dataset folder (any format vantage reads)")
            ->required();
    app.add_option("--out", args.out_dir, "Output folder")->required();
    app.add_option("--engine", engine, "legacy (ScalableTSDFVolume) | tensor (VoxelBlockGrid)")
            ->check(CLI::IsMember({"legacy", "tensor"}))
            ->capture_default_str();
    app.add_option("--voxel-size", args.voxel_size_m, "Voxel edge, metres")->capture_default_str();
    app.add_option("--trunc-voxels", args.trunc_voxels, "Truncation distance, voxels")
            ->capture_default_str();
    app.add_option("--max-frames", args.max_frames, "Depth frames fused at most (0 = all)")
            ->capture_default_str();
    app.add_option("--stride", args.stride, "Fuse every K-th depth frame")->capture_default_str();
    app.add_option("--depth-min", args.depth_min_m, "Nearer depth is dropped, metres")
            ->capture_default_str();
    app.add_option("--depth-max", args.depth_max_m, "Farther depth is dropped, metres")
            ->capture_default_str();
    app.add_option("--max-dt", args.max_dt_s, "Depth-colour association window, seconds")
            ->capture_default_str();
    app.add_flag("--no-color", no_color, "Fuse depth only (Open3D NoColor / no colour attribute)");
    app.add_option("--warmup", args.warmup_frames, "Frames left out of the timing statistics")
            ->capture_default_str();
    app.add_option("--block-resolution", args.block_resolution,
                   "Voxels per ScalableTSDFVolume unit / VoxelBlockGrid block edge")
            ->capture_default_str();
    app.add_option("--depth-sampling-stride", args.depth_sampling_stride,
                   "legacy: pixel stride when finding the touched units")
            ->capture_default_str();
    app.add_option("--block-count", args.block_count, "tensor: initial hash-map capacity, blocks")
            ->capture_default_str();
    app.add_option("--weight-threshold", args.weight_threshold,
                   "tensor: marching cubes needs weight > this at all 8 corners")
            ->capture_default_str();
    app.add_option("--raycast", args.raycast_poses,
                   "tensor: after fusion, raycast the camera and poses of this JSON file")
            ->check(CLI::ExistingFile);
    app.add_option("--raycast-repeats", args.raycast_repeats, "Raycasts per pose (median kept)")
            ->capture_default_str();
    bool no_mesh = false;
    app.add_flag("--no-mesh", no_mesh, "Skip mesh extraction");
    app.add_option("--format", format, "Dataset format: auto|tum|frames|redwood|replica|middlebury")
            ->capture_default_str();
    app.add_option("--intrinsics", args.reader.intrinsics_file,
                   "Intrinsics file overriding the folder's")
            ->check(CLI::ExistingFile);
    app.add_option("--camera", args.reader.tum_camera, "TUM intrinsics preset")
            ->capture_default_str();
    app.add_option("--depth-scale", args.reader.depth_scale,
                   "Stored depth units per metre (0 = the format's own)")
            ->capture_default_str();
    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        const int code = app.exit(e);
        return code == 0 ? 0 : 2;
    }

    o3d::utility::SetVerbosityLevel(o3d::utility::VerbosityLevel::Warning);
    const char* wait_policy = std::getenv("OMP_WAIT_POLICY");
    if (wait_policy == nullptr || Lower(wait_policy) != "passive") {
        std::cerr << "open3d_fusion_peer: warning: OMP_WAIT_POLICY is "
                  << (wait_policy ? wait_policy : "unset")
                  << ", not passive: OpenMP threads spin between parallel regions and the "
                     "timings mean little on a busy machine\n";
    }
    try {
        args.engine = engine == "tensor" ? EngineKind::kTensor : EngineKind::kLegacy;
        args.color = !no_color;
        args.mesh = !no_mesh;
        args.reader.format = vantage::ParseDatasetFormat(format);
        const nlohmann::json j = RunPeer(args);
        const auto& t = j["integrate_ms"];
        std::cout << j["engine"].get<std::string>() << ": " << j["frames_fused"] << " frames, "
                  << "integrate median " << t["median"].get<double>() << " ms, p90 "
                  << t["p90"].get<double>() << " ms, mesh " << j["mesh_seconds"].get<double>()
                  << " s, " << (j["mesh"].is_null() ? nlohmann::json(0) : j["mesh"]["triangles"])
                  << " triangles, peak RSS " << j["peak_rss_bytes"].get<std::int64_t>() / 1048576
                  << " MiB, " << j["threads"] << " threads -> " << args.out_dir << "\n";
    } catch (const vantage::InvalidArgument& e) {
        std::cerr << "open3d_fusion_peer: usage error: " << e.what() << "\n";
        return 2;
    } catch (const std::exception& e) {  // vantage::Error, Open3D's LogError, cv::Exception
        std::cerr << "open3d_fusion_peer: error: " << e.what() << "\n";
        return 1;
    }
    return 0;
}
