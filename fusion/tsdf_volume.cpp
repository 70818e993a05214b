#include "fusion/tsdf_volume.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <mutex>

#include <unistd.h>

#include <openvdb/io/File.h>
#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include "fusion/internal/tsdf_update.h"

namespace vantage {
namespace {

using openvdb::Coord;
using openvdb::Index;
using FloatLeaf = openvdb::FloatGrid::TreeType::LeafNodeType;
using ColorLeaf = openvdb::Vec3SGrid::TreeType::LeafNodeType;
constexpr int kLeafDim = FloatLeaf::DIM;  // 8
constexpr int kLeafLog2 = FloatLeaf::LOG2DIM;
// Samples across the band per pixel: steps of at most half a leaf up to 64 voxels of band.
constexpr int kMaxBandSteps = 17;

void InitOpenVdb() {
    static std::once_flag once;
    std::call_once(once, [] { openvdb::initialize(); });
}

openvdb::math::Transform::Ptr MakeTransform(double voxel, const Eigen::Vector3d& origin) {
    auto xf = openvdb::math::Transform::createLinearTransform(voxel);
    xf->postTranslate(openvdb::Vec3d(origin.x(), origin.y(), origin.z()));
    return xf;
}


struct LeafKey {
    int x, y, z;
    bool operator<(const LeafKey& o) const {
        return x != o.x ? x < o.x : (y != o.y ? y < o.y : z < o.z);
    }
    bool operator==(const LeafKey& o) const { return x == o.x && y == o.y && z == o.z; }
};

/// floor(x + 0.5) without a libm call (the baseline x86-64 target has no SSE4.1 roundss).
inline int RoundToInt(float x) {
    const float y = x + 0.5f;
    const int i = static_cast<int>(y);  // truncates toward zero
    return i - (y < static_cast<float>(i));
}

constexpr int kPackBits = 21;
constexpr std::int64_t kPackBias = std::int64_t{1} << (kPackBits - 1);
constexpr std::uint64_t kPackMask = (std::uint64_t{1} << kPackBits) - 1;

/// Leaf of voxel (i, j, k) as one 64-bit key: 21 bits per axis of leaf coordinates
/// (+-2^20 leaves = +-8.4 M voxels around the volume origin).
inline std::uint64_t PackLeaf(int i, int j, int k) {
    const auto f = [](int v) {
        return static_cast<std::uint64_t>((v >> kLeafLog2) + kPackBias) & kPackMask;
    };
    return (f(i) << (2 * kPackBits)) | (f(j) << kPackBits) | f(k);
}
inline LeafKey UnpackLeaf(std::uint64_t key) {
    const auto g = [](std::uint64_t bits) {
        return static_cast<int>(static_cast<std::int64_t>(bits & kPackMask) - kPackBias)
               << kLeafLog2;
    };
    return {g(key >> (2 * kPackBits)), g(key >> kPackBits), g(key)};
}

/// Open-addressing hash set of packed leaf keys (a frame touches thousands of leaves but its
/// pixels name them hundreds of thousands of times).
class LeafSet {
  public:
    LeafSet() : slots_(std::size_t{1} << 12, kEmpty) {}
    void Insert(std::uint64_t key) {
        if (2 * (size_ + 1) > slots_.size()) Grow();
        InsertNoGrow(key);
    }
    void AppendTo(std::vector<LeafKey>& out) const {
        for (const std::uint64_t k : slots_) {
            if (k != kEmpty) out.push_back(UnpackLeaf(k));
        }
    }

  private:
    static constexpr std::uint64_t kEmpty = ~std::uint64_t{0};
    void InsertNoGrow(std::uint64_t key) {
        const std::size_t mask = slots_.size() - 1;
        // Fibonacci hashing: the TOP bits of the product depend on every bit of the key.
        std::size_t i = static_cast<std::size_t>((key * 0x9E3779B97F4A7C15ull) >> shift_);
        while (slots_[i] != kEmpty) {
            if (slots_[i] == key) return;
            i = (i + 1) & mask;
        }
        slots_[i] = key;
        ++size_;
    }
    void Grow() {
        std::vector<std::uint64_t> old(slots_.size() * 2, kEmpty);
        old.swap(slots_);
        --shift_;
        size_ = 0;
        for (const std::uint64_t k : old) {
            if (k != kEmpty) InsertNoGrow(k);
        }
    }
    std::vector<std::uint64_t> slots_;
    std::size_t size_ = 0;
    int shift_ = 64 - 12;  // 64 - log2(slots_.size())
};

/// Camera model in float, relative to the volume frame (volume coordinates in voxels).
struct CamInVolume {
    Eigen::Matrix3f R;  // cam_from_volume rotation
    Eigen::Vector3f t;  // cam_from_volume translation, m
    float fx, fy, cx, cy;
    int width, height;
};

CamInVolume MakeCam(const PinholeIntrinsics& K, const Pose& world_from_cam,
                    const Eigen::Vector3d& origin) {
    Pose volume_from_cam = world_from_cam;
    volume_from_cam.translation() -= origin;  // double: exact for far-away scenes
    const Pose cam_from_volume = volume_from_cam.inverse();
    CamInVolume c;
    c.R = cam_from_volume.linear().cast<float>();
    c.t = cam_from_volume.translation().cast<float>();
    c.fx = K.fx;
    c.fy = K.fy;
    c.cx = K.cx;
    c.cy = K.cy;
    c.width = K.width;
    c.height = K.height;
    return c;
}

}  // namespace

const char* ToString(Weighting w) {
    return w == Weighting::kConstant ? "constant" : "linear";
}

Weighting ParseWeighting(const std::string& name) {
    if (name == "constant") return Weighting::kConstant;
    if (name == "linear") return Weighting::kLinearBehind;
    throw InvalidArgument("unknown weighting '" + name + "' (expected constant or linear)");
}

void FusionOptions::Validate() const {
    VANTAGE_CHECK_ARG(std::isfinite(voxel_size_m) && voxel_size_m > 0,
                      "FusionOptions::voxel_size_m = " << voxel_size_m);
    VANTAGE_CHECK_ARG(std::isfinite(trunc_voxels) && trunc_voxels >= 1.f && trunc_voxels <= 32.f,
                      "FusionOptions::trunc_voxels = " << trunc_voxels);
    VANTAGE_CHECK_ARG(std::isfinite(max_weight) && max_weight >= 0.f,
                      "FusionOptions::max_weight = " << max_weight);
    VANTAGE_CHECK_ARG(std::isfinite(depth_min_m) && depth_min_m > 0.f,
                      "FusionOptions::depth_min_m = " << depth_min_m);
    VANTAGE_CHECK_ARG(std::isfinite(depth_max_m) && depth_max_m > depth_min_m,
                      "FusionOptions::depth_max_m = " << depth_max_m << ", depth_min_m = "
                                                      << depth_min_m);
    VANTAGE_CHECK_ARG(std::isfinite(min_weight) && min_weight >= 0.f,
                      "FusionOptions::min_weight = " << min_weight);
}

TsdfVolume::TsdfVolume(const FusionOptions& options) : options_(options) {
    options_.Validate();
    InitOpenVdb();
    const float trunc = static_cast<float>(options_.trunc_m());
    tsdf_ = openvdb::FloatGrid::create(trunc);
    tsdf_->setName("tsdf");
    tsdf_->setGridClass(openvdb::GRID_LEVEL_SET);
    weight_ = openvdb::FloatGrid::create(0.f);
    weight_->setName("weight");
    if (options_.integrate_color) {
        color_ = openvdb::Vec3SGrid::create(openvdb::Vec3s(0.f));
        color_->setName("color");
    }
    SetOrigin(Eigen::Vector3d::Zero());
    origin_set_ = false;
}

TsdfVolume TsdfVolume::Clone() const {
    TsdfVolume copy(options_);
    copy.origin_m_ = origin_m_;
    copy.origin_set_ = origin_set_;
    copy.frames_ = frames_;
    copy.tsdf_ = tsdf_->deepCopy();
    copy.weight_ = weight_->deepCopy();
    if (color_) copy.color_ = color_->deepCopy();
    return copy;
}

void TsdfVolume::SetOrigin(const Eigen::Vector3d& origin_m) {
    VANTAGE_CHECK_ARG(frames_ == 0, "TsdfVolume::SetOrigin after " << frames_ << " frames");
    VANTAGE_CHECK_ARG(origin_m.allFinite(), "TsdfVolume::SetOrigin: non-finite origin");
    origin_m_ = origin_m;
    origin_set_ = true;
    const auto xf = MakeTransform(options_.voxel_size_m, origin_m_);
    tsdf_->setTransform(xf);
    weight_->setTransform(xf->copy());
    if (color_) color_->setTransform(xf->copy());
}

Pose TsdfVolume::VolumeFromWorld() const {
    Pose p = Pose::Identity();
    p.translation() = -origin_m_;
    return p;
}

VolumeStats TsdfVolume::Stats() const {
    VolumeStats s;
    s.leaves = tsdf_->tree().leafCount();
    s.active_voxels = weight_->tree().activeVoxelCount();
    s.bytes = tsdf_->memUsage() + weight_->memUsage() + (color_ ? color_->memUsage() : 0);
    return s;
}

IntegrationStats TsdfVolume::Integrate(const DepthFrame& frame, const ColorFrame* color) {
    const auto start = std::chrono::steady_clock::now();
    frame.K.Validate();
    VANTAGE_CHECK_ARG(frame.depth.cols == frame.K.width && frame.depth.rows == frame.K.height,
                      "TsdfVolume::Integrate: depth is " << frame.depth.cols << "x"
                                                         << frame.depth.rows
                                                         << " but K is " << frame.K.width << "x"
                                                         << frame.K.height);
    ValidatePose(frame.world_from_cam, "TsdfVolume::Integrate depth pose");
    const bool use_color = color_ && color && !color->image.empty();
    if (use_color) {
        color->K.Validate();
        VANTAGE_CHECK_ARG(color->image.cols == color->K.width &&
                                  color->image.rows == color->K.height,
                          "TsdfVolume::Integrate: colour is " << color->image.cols << "x"
                                                              << color->image.rows << " but K is "
                                                              << color->K.width << "x"
                                                              << color->K.height);
        ValidatePose(color->world_from_cam, "TsdfVolume::Integrate colour pose");
    }
    if (!origin_set_) {
        // Snap to the voxel grid so that the volume frame's voxel centres are world voxel
        // centres of the same lattice whatever the first pose.
        const Eigen::Vector3d c = frame.world_from_cam.translation();
        const double s = options_.voxel_size_m;
        SetOrigin(Eigen::Vector3d(std::round(c.x() / s) * s, std::round(c.y() / s) * s,
                                  std::round(c.z() / s) * s));
    }

    IntegrationStats stats;
    const CamInVolume cam = MakeCam(frame.K, frame.world_from_cam, origin_m_);
    const float voxel = static_cast<float>(options_.voxel_size_m);
    const float inv_voxel = 1.f / voxel;
    const float trunc = static_cast<float>(options_.trunc_m());
    const float dmin = options_.depth_min_m, dmax = options_.depth_max_m;
    // volume_from_cam in float, for unprojecting band ends.
    const Eigen::Matrix3f Rvc = cam.R.transpose();
    const Eigen::Vector3f tvc = -(Rvc * cam.t);

    // 1. Leaves the truncation band touches: sample each valid pixel's ray across the band at
    //    steps of at most half a leaf, keep the distinct leaves (deterministic: sorted).
    const int band_steps = std::min(
            kMaxBandSteps,
            std::max(2, static_cast<int>(std::ceil(2.f * trunc / (0.5f * kLeafDim * voxel))) + 1));
    const float band_step_m = 2.f * trunc / (band_steps - 1);
    // Each task dedupes into its own small hash set; the merged set is sorted, so the leaf order
    // (and everything after it) does not depend on how rows were split between threads.
    tbb::enumerable_thread_specific<LeafSet> sets;
    tbb::enumerable_thread_specific<std::size_t> valid_counts(0);
    tbb::parallel_for(tbb::blocked_range<int>(0, cam.height), [&](const tbb::blocked_range<int>& r) {
        LeafSet& set = sets.local();
        std::size_t& valid = valid_counts.local();
        for (int v = r.begin(); v < r.end(); ++v) {
            const float* drow = frame.depth.ptr<float>(v);
            std::array<std::uint64_t, kMaxBandSteps> last;
            last.fill(~std::uint64_t{0});
            // Ray direction in voxel units per metre of depth: a = Rvc (x_u, y_v, 1) / voxel,
            // so the band sample at depth z is a z + tvc / voxel (three FMAs).
            const Eigen::Vector3f row_dir =
                    (Rvc.col(1) * ((v - cam.cy) / cam.fy) + Rvc.col(2)) * inv_voxel;
            const Eigen::Vector3f col_step = Rvc.col(0) * (inv_voxel / cam.fx);
            const Eigen::Vector3f t_vox = tvc * inv_voxel;
            for (int u = 0; u < cam.width; ++u) {
                const float d = drow[u];
                if (!(d >= dmin && d <= dmax)) continue;  // also rejects NaN and 0
                ++valid;
                const Eigen::Vector3f a = row_dir + col_step * (u - cam.cx);
                for (int s = 0; s < band_steps; ++s) {
                    const float z = d - trunc + band_step_m * s;
                    if (z <= 0.f) continue;
                    const Eigen::Vector3f q = a * z + t_vox;
                    const std::uint64_t key = PackLeaf(RoundToInt(q.x()), RoundToInt(q.y()),
                                                       RoundToInt(q.z()));
                    if (key == last[s]) continue;  // neighbours mostly share leaves
                    set.Insert(key);
                    last[s] = key;
                }
            }
        }
    });
    std::vector<LeafKey> band;
    for (const LeafSet& set : sets) set.AppendTo(band);
    for (const std::size_t n : valid_counts) stats.valid_pixels += n;
    std::sort(band.begin(), band.end());
    band.erase(std::unique(band.begin(), band.end()), band.end());

    // 2. Serial topology change on all grids (never from several threads).
    auto& tsdf_tree = tsdf_->tree();
    auto& weight_tree = weight_->tree();
    std::vector<FloatLeaf*> leaves;
    std::vector<char> is_new;
    leaves.reserve(band.size());
    for (const LeafKey& k : band) {
        const Coord c(k.x, k.y, k.z);
        FloatLeaf* leaf = tsdf_tree.probeLeaf(c);
        const bool fresh = leaf == nullptr;
        if (fresh) {
            leaf = tsdf_tree.touchLeaf(c);
            weight_tree.touchLeaf(c);
            if (color_) color_->tree().touchLeaf(c);
        }
        leaves.push_back(leaf);
        is_new.push_back(fresh ? 1 : 0);
    }
    // Carving also visits the existing leaves in the frustum that the band did not touch.
    if (options_.carve) {
        const float radius = 0.5f * std::sqrt(3.f) * kLeafDim * voxel;
        std::vector<FloatLeaf*> extra;
        for (auto it = tsdf_tree.beginLeaf(); it; ++it) {
            const Coord o = it->origin();
            const Eigen::Vector3f centre =
                    (Eigen::Vector3f(o.x(), o.y(), o.z()) + Eigen::Vector3f::Constant(3.5f)) * voxel;
            const Eigen::Vector3f pc = cam.R * centre + cam.t;
            if (pc.z() + radius < dmin || pc.z() - radius > dmax + trunc) continue;
            const float z = std::max(pc.z(), 1e-3f);
            const float ru = radius * cam.fx / z, rv = radius * cam.fy / z;
            const float u = cam.fx * pc.x() / z + cam.cx, v = cam.fy * pc.y() / z + cam.cy;
            if (pc.z() > radius &&
                (u + ru < -0.5f || u - ru > cam.width - 0.5f || v + rv < -0.5f ||
                 v - rv > cam.height - 0.5f)) {
                continue;
            }
            if (!std::binary_search(band.begin(), band.end(), LeafKey{o.x(), o.y(), o.z()})) {
                extra.push_back(&*it);
            }
        }
        for (FloatLeaf* l : extra) {
            leaves.push_back(l);
            is_new.push_back(0);
        }
    }
    stats.leaves_updated = leaves.size();

    // 3. Voxel updates, in parallel over leaves; each voxel is written by exactly one task.
    const CamInVolume ccam = use_color ? MakeCam(color->K, color->world_from_cam, origin_m_) : cam;
    const Weighting weighting = options_.weighting;
    const float max_weight = options_.max_weight;
    const bool carve = options_.carve;
    std::vector<std::size_t> updated(leaves.size(), 0), carved(leaves.size(), 0);
    const float width_f = static_cast<float>(cam.width), height_f = static_cast<float>(cam.height);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, leaves.size()),
                      [&, trunc, dmin, dmax, carve, weighting, max_weight, voxel](
                              const tbb::blocked_range<std::size_t>& r) {
        for (std::size_t li = r.begin(); li < r.end(); ++li) {
            FloatLeaf& tleaf = *leaves[li];
            const Coord o = tleaf.origin();
            FloatLeaf* wleaf = weight_tree.probeLeaf(o);
            ColorLeaf* cleaf = use_color ? color_->tree().probeLeaf(o) : nullptr;
            float* tsdf_buf = tleaf.buffer().data();
            float* w_buf = wleaf->buffer().data();
            // Locals, not captures: the stores into the leaf buffers could alias captured floats
            // and would force the compiler to reload every constant per voxel.
            const float fx = cam.fx, fy = cam.fy, cx = cam.cx + 0.5f, cy = cam.cy + 0.5f;
            const float wf = width_f, hf = height_f;
            const unsigned char* depth_data = frame.depth.data;
            const std::size_t depth_step = frame.depth.step[0];
            std::size_t n_up = 0, n_carve = 0;
            const Eigen::Vector3f dz = cam.R.col(2) * voxel;
            for (int x = 0; x < kLeafDim; ++x) {
                for (int y = 0; y < kLeafDim; ++y) {
                    const Eigen::Vector3f p0 =
                            Eigen::Vector3f(o.x() + x, o.y() + y, o.z()) * voxel;
                    Eigen::Vector3f pc = cam.R * p0 + cam.t;
                    for (int z = 0; z < kLeafDim; ++z, pc += dz) {
                        if (pc.z() <= 0.f) continue;
                        const float inv_z = 1.f / pc.z();
                        // Nearest pixel: u + 0.5 in [0, width) truncates to it exactly.
                        const float uh = fx * pc.x() * inv_z + cx;
                        const float vh = fy * pc.y() * inv_z + cy;
                        if (!(uh >= 0.f && vh >= 0.f && uh < wf && vh < hf)) continue;
                        const int u = static_cast<int>(uh), v = static_cast<int>(vh);
                        const float d = reinterpret_cast<const float*>(
                                depth_data + depth_step * static_cast<std::size_t>(v))[u];
                        if (!(d >= dmin && d <= dmax)) continue;
                        const float sdf = d - pc.z();
                        if (sdf < -trunc) continue;
                        const bool free_space = sdf > trunc;
                        if (free_space && !carve) continue;
                        const float w = internal::ObservationWeight(weighting, sdf, trunc);
                        if (w <= 0.f) continue;
                        const Index n = static_cast<Index>((x << 6) | (y << 3) | z);
                        const internal::VoxelUpdate up = internal::FuseVoxel(
                                tsdf_buf[n], w_buf[n], std::min(sdf, trunc), w, max_weight);
                        if (cleaf && !free_space) {
                            const Eigen::Vector3f p =
                                    Eigen::Vector3f(o.x() + x, o.y() + y, o.z() + z) * voxel;
                            const Eigen::Vector3f q = ccam.R * p + ccam.t;
                            if (q.z() > 0.f) {
                                const int cu = static_cast<int>(
                                        std::floor(ccam.fx * q.x() / q.z() + ccam.cx + 0.5f));
                                const int cv = static_cast<int>(
                                        std::floor(ccam.fy * q.y() / q.z() + ccam.cy + 0.5f));
                                if (cu >= 0 && cv >= 0 && cu < ccam.width && cv < ccam.height) {
                                    const cv::Vec3b& bgr = color->image(cv, cu);
                                    const openvdb::Vec3s obs(bgr[0], bgr[1], bgr[2]);
                                    const float a = w / (w_buf[n] + w);
                                    const openvdb::Vec3s old = cleaf->getValue(n);
                                    cleaf->setValueOn(n, old + (obs - old) * a);
                                }
                            }
                        }
                        tleaf.setValueOn(n, up.tsdf);
                        wleaf->setValueOn(n, up.weight);
                        if (cleaf && !cleaf->isValueOn(n)) cleaf->setValueOn(n);
                        ++n_up;
                        n_carve += free_space;
                    }
                }
            }
            updated[li] = n_up;
            carved[li] = n_carve;
        }
    });
    // 4. New leaves that no voxel update reached hold nothing: remove them again, so that free
    //    space never stays allocated.
    for (std::size_t li = 0; li < leaves.size(); ++li) {
        stats.voxels_updated += updated[li];
        stats.voxels_carved += carved[li];
        if (!is_new[li]) continue;
        if (updated[li] == 0) {
            const Coord o = leaves[li]->origin();
            delete tsdf_tree.stealNode<FloatLeaf>(o, tsdf_->background(), false);
            delete weight_tree.stealNode<FloatLeaf>(o, 0.f, false);
            if (color_) delete color_->tree().stealNode<ColorLeaf>(o, openvdb::Vec3s(0.f), false);
        } else {
            ++stats.leaves_allocated;
        }
    }
    ++frames_;
    stats.seconds =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return stats;
}

void TsdfVolume::Save(const std::string& path) const {
    namespace fs = std::filesystem;
    auto tsdf = tsdf_->copyGrid();  // shares the tree; metadata on the copy only
    tsdf->insertMeta("vantage_voxel_size_m", openvdb::DoubleMetadata(options_.voxel_size_m));
    tsdf->insertMeta("vantage_trunc_voxels", openvdb::FloatMetadata(options_.trunc_voxels));
    tsdf->insertMeta("vantage_weighting", openvdb::StringMetadata(ToString(options_.weighting)));
    tsdf->insertMeta("vantage_max_weight", openvdb::FloatMetadata(options_.max_weight));
    tsdf->insertMeta("vantage_depth_min_m", openvdb::FloatMetadata(options_.depth_min_m));
    tsdf->insertMeta("vantage_depth_max_m", openvdb::FloatMetadata(options_.depth_max_m));
    tsdf->insertMeta("vantage_min_weight", openvdb::FloatMetadata(options_.min_weight));
    tsdf->insertMeta("vantage_carve", openvdb::BoolMetadata(options_.carve));
    tsdf->insertMeta("vantage_origin_m",
                     openvdb::Vec3DMetadata(openvdb::Vec3d(origin_m_.x(), origin_m_.y(),
                                                           origin_m_.z())));
    tsdf->insertMeta("vantage_origin_set", openvdb::BoolMetadata(origin_set_));
    tsdf->insertMeta("vantage_frames", openvdb::Int64Metadata(static_cast<int64_t>(frames_)));
    openvdb::GridPtrVec grids{tsdf, weight_};
    if (color_) grids.push_back(color_);
    static std::atomic<unsigned> counter{0};
    const std::string tmp = path + ".tmp" + std::to_string(::getpid()) + "_" +
                            std::to_string(counter++);
    try {
        openvdb::io::File file(tmp);
        file.write(grids);
        file.close();
    } catch (const openvdb::Exception& e) {
        std::error_code ec;
        fs::remove(tmp, ec);
        throw IoError(path, std::string("cannot write the volume: ") + e.what());
    }
    std::error_code ec;
    fs::rename(tmp, path, ec);
    if (ec) {
        fs::remove(tmp, ec);
        throw IoError(path, "cannot rename the finished temporary file into place");
    }
}

TsdfVolume TsdfVolume::Load(const std::string& path) {
    InitOpenVdb();
    if (!std::filesystem::is_regular_file(path)) throw IoError(path, "file does not exist");
    openvdb::GridPtrVecPtr grids;
    try {
        openvdb::io::File file(path);
        file.open();
        grids = file.getGrids();
        file.close();
    } catch (const openvdb::Exception& e) {
        throw IoError(path, std::string("not a readable .vdb file: ") + e.what());
    }
    openvdb::FloatGrid::Ptr tsdf, weight;
    openvdb::Vec3SGrid::Ptr color;
    for (const auto& g : *grids) {
        if (g->getName() == "tsdf") tsdf = openvdb::gridPtrCast<openvdb::FloatGrid>(g);
        if (g->getName() == "weight") weight = openvdb::gridPtrCast<openvdb::FloatGrid>(g);
        if (g->getName() == "color") color = openvdb::gridPtrCast<openvdb::Vec3SGrid>(g);
    }
    if (!tsdf || !weight) throw IoError(path, "no 'tsdf' and 'weight' float grids");
    FusionOptions o;
    try {
        o.voxel_size_m = tsdf->metaValue<double>("vantage_voxel_size_m");
        o.trunc_voxels = tsdf->metaValue<float>("vantage_trunc_voxels");
        o.weighting = ParseWeighting(tsdf->metaValue<std::string>("vantage_weighting"));
        o.max_weight = tsdf->metaValue<float>("vantage_max_weight");
        o.depth_min_m = tsdf->metaValue<float>("vantage_depth_min_m");
        o.depth_max_m = tsdf->metaValue<float>("vantage_depth_max_m");
        o.min_weight = tsdf->metaValue<float>("vantage_min_weight");
        o.carve = tsdf->metaValue<bool>("vantage_carve");
        o.integrate_color = color != nullptr;
        o.Validate();
    } catch (const openvdb::Exception& e) {
        throw IoError(path, std::string("missing vantage metadata: ") + e.what());
    } catch (const InvalidArgument& e) {
        throw IoError(path, std::string("bad vantage metadata: ") + e.what());
    }
    TsdfVolume vol(o);
    const openvdb::Vec3d org = tsdf->metaValue<openvdb::Vec3d>("vantage_origin_m");
    vol.SetOrigin(Eigen::Vector3d(org.x(), org.y(), org.z()));
    vol.origin_set_ = tsdf->metaValue<bool>("vantage_origin_set");
    vol.frames_ = static_cast<std::size_t>(tsdf->metaValue<int64_t>("vantage_frames"));
    for (const char* key : {"vantage_voxel_size_m", "vantage_trunc_voxels", "vantage_weighting",
                            "vantage_max_weight", "vantage_depth_min_m", "vantage_depth_max_m",
                            "vantage_min_weight", "vantage_carve", "vantage_origin_m",
                            "vantage_origin_set", "vantage_frames"}) {
        tsdf->removeMeta(key);
    }
    tsdf->setTransform(vol.tsdf_->transformPtr());
    weight->setTransform(vol.weight_->transformPtr());
    vol.tsdf_ = tsdf;
    vol.weight_ = weight;
    if (color) {
        color->setTransform(vol.color_->transformPtr());
        vol.color_ = color;
    }
    return vol;
}

}  // namespace vantage
