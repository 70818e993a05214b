#pragma once
/// @file
/// The three depth protocols users compare (reference thesis 4.3, 5.1): per colour frame,
/// - single: the synchronized raw depth frame, in the colour camera;
/// - integrated: a raycast, at the colour pose, of the TSDF fused from every depth frame so far;
/// - carved: the same with space carving.
/// Fusion and raycast alternate frame by frame, as a live system runs them.

#include <cstddef>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "datasets/resample.h"
#include "datasets/sequence.h"
#include "fusion/tsdf_volume.h"
#include "raycast/tsdf_raycaster.h"

namespace vantage {

enum class DepthProtocol { kSingle, kIntegrated, kCarved };
const char* ToString(DepthProtocol p);
/// "single", "integrated" or "carved". @throws vantage::InvalidArgument otherwise.
DepthProtocol ParseDepthProtocol(const std::string& name);

/// Depth of one camera re-expressed in another: every valid pixel is unprojected, moved by
/// to_from_from and splatted to its nearest pixel of K_to with a z-buffer (the nearest depth
/// wins). Identity extrinsics with equal intrinsics return a copy.
/// @throws vantage::InvalidArgument if the depth size differs from K_from or a pose is not rigid.
DepthImage ReprojectDepth(const DepthImage& depth,
                          const PinholeIntrinsics& K_from,
                          const Pose& to_from_from,
                          const PinholeIntrinsics& K_to);

struct DepthProtocolOptions {
    DepthProtocol protocol = DepthProtocol::kIntegrated;
    FusionOptions fusion;  // its `carve` is set by the protocol
    RaycastOptions raycast;
    double color_max_dt_s = 0.02;  // colour fused with a depth frame: nearest within this, s
    /// Output size (`--size`): the colour camera centre-cropped to this aspect and scaled
    /// (datasets/resample.h); 0 x 0 = the colour camera as it is.
    int width = 0, height = 0;
};

/// One output: a depth map aligned to a colour frame.
struct ProtocolFrame {
    std::size_t depth_index = 0;  // the last depth frame used
    std::size_t color_index = 0;  // the colour frame the depth is aligned to
    Timestamp color_t = 0;
    Pose world_from_color = Pose::Identity();
    DepthImage depth;     // metres in the output camera (output_K()), 0 = invalid
    double fuse_ms = 0;   // integration of this depth frame (0 for single)
    double depth_ms = 0;  // raycast (integrated, carved) or reprojection (single)
};

/// Runs a protocol over a sequence one depth frame at a time.
class DepthProtocolRunner {
   public:
    /// @throws vantage::InvalidArgument on invalid options.
    DepthProtocolRunner(const Sequence& sequence, const DepthProtocolOptions& options);

    /// Takes depth frame i (fusing it for integrated/carved) and, when `render`, returns the
    /// depth map of the colour frame the synchronization rule picks: the latest colour frame at
    /// or before the depth timestamp. std::nullopt when the frame has no pose, no colour frame
    /// precedes it, or the colour frame has no pose. Frames must come in increasing order.
    /// @throws vantage::IoError on unreadable images.
    std::optional<ProtocolFrame> Step(std::size_t depth_index, bool render = true);

    /// The camera of the output depth maps.
    const PinholeIntrinsics& output_K() const { return out_K_; }
    /// The volume (nullptr for the single protocol).
    const TsdfVolume* volume() const { return volume_.get(); }
    std::size_t frames_fused() const { return fused_; }

   private:
    const Sequence* seq_;
    DepthProtocolOptions options_;
    PinholeIntrinsics out_K_;
    std::vector<Timestamp> color_t_;
    std::vector<long> fuse_color_of_;  // colour fused with each depth frame, -1 = none
    std::unique_ptr<TsdfVolume> volume_;
    std::unique_ptr<TsdfRaycaster> caster_;
    std::size_t fused_ = 0;
    long last_index_ = -1;
};

}  // namespace vantage
