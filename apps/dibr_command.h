#pragma once
/// @file
/// `vantage dibr DATASET --out DIR`: the view through the tablet. Per colour frame (depth from
/// the single, integrated or carved protocol), restores the depth, warps depth and colour into
/// the virtual camera (the eye behind the screen, or an explicit camera) and fills the
/// disocclusions; writes DIR/color/<t>.png, DIR/depth/<t>.png (16-bit mm), with --save-stages
/// the rows of the thesis's Figure 5.3 under DIR/stages/, and DIR/summary.json. Also the
/// benchmark `vantage bench dibr` (bench_dibr_command.cpp).

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "datasets/readers.h"
#include "dibr/pipeline.h"
#include "raycast/depth_protocols.h"

namespace vantage::apps {

struct DibrArgs {
    std::string dataset;
    ReaderOptions reader;
    std::string out_dir;
    DepthProtocolOptions depth;                  // protocol and --size
    ViewSynthesisOptions synthesis;              // restore, warp, disocclusion
    ScreenModel screen;                          // its pixel grid defaults to the output size
    bool screen_px_given = false;                // --screen set the pixel grid
    Eigen::Vector3d eye_in_screen_m{0, 0, 0.15};  // --eye
    std::optional<int> target_offset;            // --target-offset K (<= 0)
    std::string target_pose_file;                // --target-pose (world_from_target 4x4)
    std::string target_intrinsics_file;          // --target-intrinsics (at the output size)
    bool history = false;                        // fill from a raycast of the fused volume
    bool save_stages = false;
    int max_frames = 0;  // output frames, 0 = all
    int stride = 1;      // an output every stride-th depth frame, >= 1
    bool overwrite = false;
    bool quiet = false;
};

/// Runs the pipeline; returns summary.json's content: options echo, the virtual camera,
/// per-frame timings and hole counts, per-stage median / p90 / mean ms, frames per second of
/// restore + warp + disocclusion and of the whole loop, and with --target-offset the PSNR
/// against the target frame's real colour (in the warp's overlap and on all pixels).
/// @throws vantage::InvalidArgument on bad arguments, vantage::IoError on unreadable data or
///         existing outputs without overwrite.
nlohmann::json RunDibr(const DibrArgs& args);

/// The pixels of holes (a mask of cam's image) whose point at target_depth (the target view's
/// ground-truth z-depth, m) projects inside the source image K_source: disocclusions proper,
/// surfaces the source camera had in view but behind something. The other holes lie outside
/// what the source saw. Pixels without a valid target depth are in neither set (left 0).
cv::Mat1b DisoccludedPixels(const cv::Mat1b& holes,
                            const DepthImage& target_depth,
                            const PinholeIntrinsics& K_source,
                            const VirtualCamera& cam);

/// PSNR (8-bit peak) of a against b over mask's nonzero pixels (all when empty); +inf when
/// identical, NaN when the mask is empty.
double Psnr(const ColorImage& a, const ColorImage& b, const cv::Mat1b& mask = cv::Mat1b());
/// Mean SSIM (Wang et al. 2004: 11x11 Gaussian, sigma 1.5, K1 0.01, K2 0.03) of the luma of a
/// and b over mask's nonzero pixels (all when empty).
double Ssim(const ColorImage& a, const ColorImage& b, const cv::Mat1b& mask = cv::Mat1b());
/// Mean absolute difference per channel (0-255) over the mask (all pixels if empty); NaN if the
/// mask is empty of pixels.
double MeanAbsError(const ColorImage& a, const ColorImage& b, const cv::Mat1b& mask = cv::Mat1b());

/// `vantage bench dibr`.
struct BenchDibrArgs {
    std::string datasets_root;  // folder with middlebury2003_teddy_cones (and sun3d_studyroom)
    std::string json_out = "bench_dibr.json";
    int runs = 7;          // timed repetitions per speed case (median reported), >= 1
    int sun3d_frames = 30;  // colour frames of sun3d_studyroom per protocol (0 = skip it)
    ViewSynthesisOptions synthesis;  // the options every vantage case starts from
};

/// Runs the benchmark: end-to-end speed at 320x180 and 640x480 on the built-in scene (per
/// stage, both warp back ends), quality on Middlebury teddy and cones view 2 -> 6 against
/// forward warping + cv::inpaint Navier-Stokes r = 5 and a background-side row fill, and the
/// overlap PSNR on sun3d_studyroom rendered into the frame two earlier for the three protocols.
/// @throws vantage::IoError if json_out cannot be written.
nlohmann::json RunBenchDibr(const BenchDibrArgs& args);

/// The tables `vantage bench dibr` prints.
std::string FormatBenchDibr(const nlohmann::json& result);

}  // namespace vantage::apps
