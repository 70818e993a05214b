#include "raycast/depth_protocols.h"

#include <chrono>
#include <cmath>

namespace vantage {
namespace {

double MsSince(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

bool IsIdentity(const Pose& p) {
    return (p.matrix() - Eigen::Matrix4d::Identity()).cwiseAbs().maxCoeff() < 1e-12;
}

}  // namespace

const char* ToString(DepthProtocol p) {
    switch (p) {
        case DepthProtocol::kSingle:
            return "single";
        case DepthProtocol::kIntegrated:
            return "integrated";
        case DepthProtocol::kCarved:
            return "carved";
    }
    return "?";
}

DepthProtocol ParseDepthProtocol(const std::string& name) {
    if (name == "single") return DepthProtocol::kSingle;
    if (name == "integrated") return DepthProtocol::kIntegrated;
    if (name == "carved") return DepthProtocol::kCarved;
    throw InvalidArgument("unknown depth protocol '" + name + "' (single|integrated|carved)");
}

DepthImage ReprojectDepth(const DepthImage& depth,
                          const PinholeIntrinsics& K_from,
                          const Pose& to_from_from,
                          const PinholeIntrinsics& K_to) {
    K_from.Validate();
    K_to.Validate();
    VANTAGE_CHECK_ARG(depth.cols == K_from.width && depth.rows == K_from.height,
                      "depth is " << depth.cols << "x" << depth.rows << " but its camera is "
                                  << K_from.width << "x" << K_from.height);
    ValidatePose(to_from_from, "reprojection extrinsics");
    if (K_from == K_to && IsIdentity(to_from_from)) return depth.clone();
    DepthImage out(K_to.height, K_to.width, 0.f);
    const Eigen::Matrix3f R = to_from_from.linear().cast<float>();
    const Eigen::Vector3f t = to_from_from.translation().cast<float>();
    for (int v = 0; v < depth.rows; ++v) {
        const float* row = depth[v];
        for (int u = 0; u < depth.cols; ++u) {
            const float d = row[u];
            if (!IsValidDepth(d)) continue;
            const Eigen::Vector3f q =
                R * K_from.Unproject(static_cast<float>(u), static_cast<float>(v), d) + t;
            if (!(q.z() > 0.f)) continue;
            const Eigen::Vector2f uv = K_to.Project(q);
            if (!K_to.Contains(uv.x(), uv.y())) continue;
            const int x = static_cast<int>(std::floor(uv.x() + 0.5f));
            const int y = static_cast<int>(std::floor(uv.y() + 0.5f));
            float& o = out(y, x);
            if (o == 0.f || q.z() < o) o = q.z();
        }
    }
    return out;
}

DepthProtocolRunner::DepthProtocolRunner(const Sequence& sequence,
                                         const DepthProtocolOptions& options)
    : seq_(&sequence), options_(options), color_t_(sequence.ColorTimestamps()) {
    VANTAGE_CHECK_ARG(std::isfinite(options.color_max_dt_s) && options.color_max_dt_s > 0,
                      "DepthProtocolOptions::color_max_dt_s = " << options.color_max_dt_s);
    options_.raycast.Validate();
    VANTAGE_CHECK_ARG(
        (options.width == 0) == (options.height == 0) && options.width >= 0 && options.height >= 0,
        "output size " << options.width << "x" << options.height);
    out_K_ = options.width > 0 ? CropResize::To(sequence.color_K.width, sequence.color_K.height,
                                                options.width, options.height)
                                     .Apply(sequence.color_K)
                               : sequence.color_K;
    if (options_.protocol == DepthProtocol::kSingle) return;
    options_.fusion.carve = options_.protocol == DepthProtocol::kCarved;
    volume_ = std::make_unique<TsdfVolume>(options_.fusion);
    caster_ = std::make_unique<TsdfRaycaster>(*volume_);
    fuse_color_of_.assign(sequence.depth.size(), -1);
    if (options_.fusion.integrate_color) {
        const auto max_dt = static_cast<Timestamp>(std::llround(options.color_max_dt_s * 1e9));
        for (const auto& a : sequence.AssociateDepthToColor(max_dt)) {
            fuse_color_of_[a.first] = static_cast<long>(a.second);
        }
    }
}

std::optional<ProtocolFrame> DepthProtocolRunner::Step(std::size_t i, bool render) {
    VANTAGE_CHECK_ARG(i < seq_->depth.size(), "depth frame " << i << " of " << seq_->depth.size());
    VANTAGE_CHECK_ARG(
        static_cast<long>(i) > last_index_,
        "depth frames must come in increasing order (" << i << " after " << last_index_ << ")");
    last_index_ = static_cast<long>(i);
    const Timestamp t_depth = seq_->depth[i].t;
    ProtocolFrame out;
    out.depth_index = i;
    std::optional<DepthFrame> frame;
    if (volume_) {
        frame = seq_->LoadDepthFrame(i);
        if (!frame) return std::nullopt;  // no pose: never fused with a made-up one
        std::optional<ColorFrame> color;
        if (fuse_color_of_[i] >= 0)
            color = seq_->LoadColorFrame(static_cast<std::size_t>(fuse_color_of_[i]));
        out.fuse_ms = volume_->Integrate(*frame, color ? &*color : nullptr).seconds * 1e3;
        ++fused_;
    }
    if (!render) return std::nullopt;
    // Thesis 4.3: integrated depth goes with the latest colour frame at or before the last fused
    // depth frame; single-frame depth with the latest colour frame at or before its capture.
    const auto ci = volume_ ? ColorForIntegratedDepth(color_t_, t_depth)
                            : ColorForSingleDepth(color_t_, t_depth);
    if (!ci) return std::nullopt;
    const auto pose = seq_->ColorPoseAt(color_t_[*ci]);
    out.color_index = *ci;
    out.color_t = color_t_[*ci];
    const auto t0 = std::chrono::steady_clock::now();
    if (volume_) {
        if (!pose) return std::nullopt;
        out.world_from_color = *pose;
        out.depth = caster_->Render(out_K_, *pose, options_.raycast).depth;
    } else {
        // The raw frame as the sensor gave it, moved into the colour camera by the extrinsics.
        if (pose) out.world_from_color = *pose;
        out.depth =
            ReprojectDepth(seq_->ReadDepth(i), seq_->depth_K, seq_->color_from_depth, out_K_);
    }
    out.depth_ms = MsSince(t0);
    return out;
}

}  // namespace vantage
