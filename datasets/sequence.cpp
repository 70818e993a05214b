#include "datasets/sequence.h"

#include <sstream>

namespace vantage {
namespace {

void CheckSize(const cv::Mat& img, const PinholeIntrinsics& K, const std::string& path,
               const char* what) {
    if (img.cols != K.width || img.rows != K.height) {
        std::ostringstream os;
        os << what << " image is " << img.cols << "x" << img.rows << " but the " << what
           << " intrinsics are " << K.width << "x" << K.height;
        throw IoError(path, os.str());
    }
}

const StreamItem& Item(const std::vector<StreamItem>& stream, std::size_t i, const char* what) {
    VANTAGE_CHECK_ARG(i < stream.size(),
                      what << " frame index " << i << " out of range [0, " << stream.size() << ")");
    return stream[i];
}

std::vector<Timestamp> Times(const std::vector<StreamItem>& stream) {
    std::vector<Timestamp> t;
    t.reserve(stream.size());
    for (const auto& s : stream) t.push_back(s.t);
    return t;
}

}  // namespace

DepthImage Sequence::ReadDepth(std::size_t i) const {
    const StreamItem& item = Item(depth, i, "depth");
    DepthImage d = ReadDepthImage(item.path, depth_encoding);
    CheckSize(d, depth_K, item.path, "depth");
    return d;
}

ColorImage Sequence::ReadColor(std::size_t i) const {
    const StreamItem& item = Item(color, i, "colour");
    ColorImage c = ReadColorImage(item.path);
    CheckSize(c, color_K, item.path, "colour");
    return c;
}

DepthImage Sequence::ReadGtDepth(std::size_t i) const {
    const StreamItem& item = Item(gt_depth, i, "ground-truth depth");
    DepthImage d = ReadDepthImage(item.path, gt_depth_encoding);
    CheckSize(d, color_K, item.path, "ground-truth depth");
    return d;
}

std::optional<Pose> Sequence::DepthPoseAt(Timestamp t) const {
    return trajectory.At(t, max_pose_gap_ns);
}

std::optional<Pose> Sequence::ColorPoseAt(Timestamp t) const {
    const auto world_from_depth = DepthPoseAt(t);
    if (!world_from_depth) return std::nullopt;
    return Pose(*world_from_depth * color_from_depth.inverse());
}

std::optional<DepthFrame> Sequence::LoadDepthFrame(std::size_t i) const {
    const StreamItem& item = Item(depth, i, "depth");
    const auto pose = DepthPoseAt(item.t);
    if (!pose) return std::nullopt;
    DepthFrame f;
    f.t = item.t;
    f.depth = ReadDepth(i);
    f.K = depth_K;
    f.world_from_cam = *pose;
    return f;
}

std::optional<ColorFrame> Sequence::LoadColorFrame(std::size_t i) const {
    const StreamItem& item = Item(color, i, "colour");
    const auto pose = ColorPoseAt(item.t);
    if (!pose) return std::nullopt;
    ColorFrame f;
    f.t = item.t;
    f.image = ReadColor(i);
    f.K = color_K;
    f.world_from_cam = *pose;
    return f;
}

std::vector<Timestamp> Sequence::DepthTimestamps() const { return Times(depth); }
std::vector<Timestamp> Sequence::ColorTimestamps() const { return Times(color); }

std::vector<Association> Sequence::AssociateDepthToColor(Timestamp max_dt_ns) const {
    return AssociateByTimestamp(DepthTimestamps(), ColorTimestamps(), max_dt_ns);
}

}  // namespace vantage
