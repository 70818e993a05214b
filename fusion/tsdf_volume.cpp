#include "fusion/tsdf_volume.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <filesystem>
#include <mutex>

#include <openvdb/io/File.h>

#include "datasets/atomic_file.h"

namespace vantage {
namespace {

void InitOpenVdb() {
    static std::once_flag once;
    std::call_once(once, [] { openvdb::initialize(); });
}

openvdb::math::Transform::Ptr MakeTransform(double voxel, const Eigen::Vector3d& origin) {
    auto xf = openvdb::math::Transform::createLinearTransform(voxel);
    xf->postTranslate(openvdb::Vec3d(origin.x(), origin.y(), origin.z()));
    return xf;
}

// The colour grid's encoding, as metadata of the saved grid, so that a later change of
// packing is detected rather than misread.
constexpr const char* kColorEncodingKey = "vantage_color_encoding";
constexpr const char* kColorEncoding = "bgr_10bit_quarter";  // fusion/packed_color.h

/// The saved colour grid as a ColorGrid: Save's own, or a float BGR grid (openvdb::Vec3SGrid,
/// the format before the packed grid) converted with EncodeColor, tiles and inactive values
/// included, so the topology stays that of the tsdf grid.
ColorGrid::Ptr ReadColorGrid(const std::string& path, const openvdb::GridBase::Ptr& grid) {
    if (auto packed = openvdb::gridPtrCast<ColorGrid>(grid)) {
        const auto encoding = packed->getMetadata<openvdb::StringMetadata>(kColorEncodingKey);
        if (!encoding || encoding->value() != kColorEncoding) {
            throw IoError(path, std::string("colour grid: int32 with encoding '") +
                                    (encoding ? encoding->value() : std::string("(none)")) +
                                    "', expected '" + kColorEncoding + "'");
        }
        packed->removeMeta(kColorEncodingKey);
        return packed;
    }
    const auto floats = openvdb::gridPtrCast<openvdb::Vec3SGrid>(grid);
    if (!floats) {
        throw IoError(path, "colour grid of type " + grid->valueType() +
                                ", expected int32 (packed BGR) or vec3s (float BGR)");
    }
    const auto encode = [](const openvdb::Vec3s& v) {
        return EncodeColor(Eigen::Vector3f(v.x(), v.y(), v.z()));
    };
    const auto& src = floats->tree();
    auto tree = std::make_shared<ColorGrid::TreeType>(src, encode(src.background()),
                                                       openvdb::TopologyCopy());
    auto acc = floats->getConstAccessor();
    for (auto it = tree->beginValueAll(); it; ++it) {
        it.setValue(encode(acc.getValue(it.getCoord())));
    }
    auto out = ColorGrid::create(tree);
    out->setName(grid->getName());
    return out;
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

const char* ToString(LimitPolicy p) {
    return p == LimitPolicy::kError ? "error" : "freeze";
}

LimitPolicy ParseLimitPolicy(const std::string& name) {
    if (name == "error") return LimitPolicy::kError;
    if (name == "freeze") return LimitPolicy::kFreeze;
    throw InvalidArgument("unknown memory-limit policy '" + name + "' (expected error or freeze)");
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
    VANTAGE_CHECK_ARG(on_limit == LimitPolicy::kError || on_limit == LimitPolicy::kFreeze,
                      "FusionOptions::on_limit = " << static_cast<int>(on_limit));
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
        color_ = ColorGrid::create(0);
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

std::size_t TsdfVolume::BytesPerLeaf() const {
    using FloatLeaf = openvdb::FloatTree::LeafNodeType;
    using ColorLeaf = ColorGrid::TreeType::LeafNodeType;
    return 2 * sizeof(FloatLeaf) + FloatLeaf::SIZE * sizeof(float) * 2 +
           (color_ ? sizeof(ColorLeaf) + ColorLeaf::SIZE * sizeof(ColorLeaf::ValueType) : 0);
}

std::size_t TsdfVolume::MaxLeaves() const {
    constexpr std::size_t kVoxelsPerLeaf = openvdb::FloatTree::LeafNodeType::SIZE;
    std::size_t cap = std::numeric_limits<std::size_t>::max();
    if (options_.max_voxels > 0) cap = std::min(cap, options_.max_voxels / kVoxelsPerLeaf);
    if (options_.max_bytes > 0) cap = std::min(cap, options_.max_bytes / BytesPerLeaf());
    return cap;
}

void TsdfVolume::Save(const std::string& path) const {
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
    tsdf->insertMeta("vantage_origin_set", openvdb::BoolMetadata(static_cast<bool>(origin_set_)));
    tsdf->insertMeta("vantage_frames", openvdb::Int64Metadata(static_cast<int64_t>(frames_)));
    openvdb::GridPtrVec grids{tsdf, weight_};
    if (color_) {
        auto color = color_->copyGrid();
        color->insertMeta(kColorEncodingKey, openvdb::StringMetadata(kColorEncoding));
        grids.push_back(color);
    }
    WriteFileAtomicWith(path, [&grids, &path](const std::string& tmp) {
        try {
            openvdb::io::File file(tmp);
            file.write(grids);
            file.close();
        } catch (const openvdb::Exception& e) {
            throw IoError(path, std::string("cannot write the volume: ") + e.what());
        }
        return true;
    });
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
    openvdb::GridBase::Ptr color_base;
    for (const auto& g : *grids) {
        if (g->getName() == "tsdf") tsdf = openvdb::gridPtrCast<openvdb::FloatGrid>(g);
        if (g->getName() == "weight") weight = openvdb::gridPtrCast<openvdb::FloatGrid>(g);
        if (g->getName() == "color") color_base = g;
    }
    if (!tsdf || !weight) throw IoError(path, "no 'tsdf' and 'weight' float grids");
    ColorGrid::Ptr color;
    if (color_base) color = ReadColorGrid(path, color_base);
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
