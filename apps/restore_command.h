#pragma once
/// @file
/// `vantage restore DATASET --out DIR [--method tv|huber|tgv] [--frames SPEC] [--size WxH]`:
/// fills the holes of the depth frames by colour-weighted TV, Huber-TV or TGV inpainting and
/// writes DIR/depth/<t>.png (16-bit mm, TUM-style names) and DIR/summary.json. Also the
/// benchmark `vantage bench restore` (bench_restore_command.cpp).

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "datasets/readers.h"
#include "dibr/edge_weights.h"
#include "dibr/tgv_inpaint.h"
#include "dibr/tv_inpaint.h"

namespace vantage::apps {

/// Restoration method of the CLI.
enum class RestoreMethod { kTv, kHuber, kTgv };
/// "tv" / "huber" / "tgv".
std::string ToString(RestoreMethod method);
/// @throws vantage::InvalidArgument on an unknown name.
RestoreMethod ParseRestoreMethod(const std::string& name);

/// Solver options of a method: huber sets huber_alpha (default 0.1 m / px), tv sets it to 0.
TvInpaintOptions DefaultTvOptions(RestoreMethod method);

/// Colour weights of the restoration: the rational law with a weight per direction
/// (EdgeWeightOptions::per_direction; see dibr/README.md "Weights per direction").
EdgeWeightOptions DefaultRestoreWeights();

struct RestoreArgs {
    std::string dataset;
    ReaderOptions reader;
    std::string out_dir;
    RestoreMethod method = RestoreMethod::kHuber;
    TvInpaintOptions tv = DefaultTvOptions(RestoreMethod::kHuber);
    TgvInpaintOptions tgv;
    EdgeWeightOptions weights = DefaultRestoreWeights();
    bool use_color = true;         // colour weights where depth and colour are registered
    std::vector<int> frames;       // depth frame indices; empty = all
    int width = 0, height = 0;     // --size (0 = native)
    double color_max_dt_s = 0.02;  // colour paired with depth within this window, > 0
    bool overwrite = false;
    bool quiet = false;
};

/// Parses --frames: "N" (the first N), "a:b" (a <= i < b), "a:b:s" or a comma list.
/// @throws vantage::InvalidArgument on a malformed spec.
std::vector<int> ParseFrameSpec(const std::string& spec);

/// Restores the selected frames; returns summary.json's content (options echo, per-frame holes,
/// components, iterations, gap, milliseconds, and medians).
/// @throws vantage::IoError on unreadable data or existing outputs without overwrite,
///         vantage::InvalidArgument on bad arguments.
nlohmann::json RunRestore(const RestoreArgs& args);

/// `vantage bench restore`.
struct BenchRestoreArgs {
    std::string datasets_root;  // folder with replica_office0 and middlebury2003_teddy_cones
    std::string json_out = "bench_restore.json";
    std::vector<std::string> only;  // dataset names to run (empty = all)
    int runs = 7;                   // timed repetitions per case (median reported), >= 1
    double hole_fraction = 0.10;    // punched holes per image, (0, 0.5]
    std::uint64_t seed = 1;
    bool sweep = true;  // the error-versus-time sweep on the built-in scene
};

/// Runs the benchmark; returns (and writes to json_out) the context, the per-dataset RMSE / MAE
/// inside the holes of every method, the timings and the sweep.
/// @throws vantage::IoError if json_out cannot be written.
nlohmann::json RunBenchRestore(const BenchRestoreArgs& args);

/// Error against run time of depth restoration on one depth map (the reference: exact depth,
/// or a sensor's own measurement) and its registered colour image at K, with holes punched as
/// `vantage bench restore` punches them (the built-in scene's sensor model plus blobs, from
/// seed): every method and baseline once ("methods": huber, tv, huber_unweighted,
/// cv_inpaint_ns, cv_inpaint_telea, fgs_normalized_conv with its best parameters; RMSE / MAE
/// against the reference in the holes where it is valid, mm, median ms over runs; "peer" true
/// for OpenCV's methods, the baselines) and the Huber solver's iteration-cap and gap-tolerance
/// sweeps ("sweep").
/// @throws vantage::InvalidArgument if runs < 1, hole_fraction is outside (0, 0.5] or the
///         sizes of depth, colour and K differ.
nlohmann::json RunRestoreTradeoff(const DepthImage& reference,
                                  const ColorImage& color,
                                  const PinholeIntrinsics& K,
                                  double hole_fraction,
                                  std::uint64_t seed,
                                  int runs);

/// The tables `vantage bench restore` prints.
std::string FormatBenchRestore(const nlohmann::json& result);

/// JSON echo of the options.
nlohmann::json ToJson(const TvInpaintOptions& o);
nlohmann::json ToJson(const TgvInpaintOptions& o);
nlohmann::json ToJson(const EdgeWeightOptions& o);

}  // namespace vantage::apps
