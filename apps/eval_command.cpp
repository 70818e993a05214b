#include <iostream>
#include <memory>
#include <chrono>
#include <cmath>
#include <iomanip>
#include <sstream>

#include "apps/commands.h"
#include "apps/cli.h"
#include "datasets/image_io.h"
#include "fusion/mesh.h"

namespace vantage::apps {
namespace {

double SecondsSince(std::chrono::steady_clock::time_point start) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

/// NaN (an empty set's statistic) becomes null explicitly rather than by the serializer's rule.
nlohmann::json Number(double v) { return std::isfinite(v) ? nlohmann::json(v) : nullptr; }

nlohmann::json MeshJson(const std::string& path, const TriangleMesh& mesh) {
    return {
        {"path", path}, {"vertices", mesh.vertices.size()}, {"triangles", mesh.triangles.size()}};
}

/// Fixed-point text for a JSON number, or "n/a" for null.
std::string Fixed(const nlohmann::json& v, double scale, int decimals) {
    if (!v.is_number()) return "n/a";
    std::ostringstream os;
    os << std::fixed << std::setprecision(decimals) << v.get<double>() * scale;
    return os.str();
}

}  // namespace

nlohmann::json RunEvalMesh(const EvalMeshArgs& args) {
    VANTAGE_CHECK_ARG(!args.mesh_path.empty(), "eval mesh: MESH is required");
    VANTAGE_CHECK_ARG(!args.gt_path.empty(), "eval mesh: GT is required");
    args.options.Validate();  // before the (possibly long) reads

    const auto t_read = std::chrono::steady_clock::now();
    const TriangleMesh mesh = ReadPly(args.mesh_path);
    const TriangleMesh gt = ReadPly(args.gt_path);
    const double read_s = SecondsSince(t_read);

    const MeshEvalResult r = EvaluateMesh(mesh, gt, args.options);
    const MeshEvalOptions& o = args.options;

    nlohmann::json j;
    j["mesh"] = MeshJson(args.mesh_path, mesh);
    j["gt"] = MeshJson(args.gt_path, gt);
    j["options"] = {{"threshold_m", o.threshold_m},       {"sample_spacing_m", o.sample_spacing_m},
                    {"max_distance_m", o.max_distance_m}, {"crop_to_mesh", o.crop_to_mesh},
                    {"crop_margin_m", o.crop_margin_m},   {"max_gt_samples", o.max_gt_samples}};
    j["result"] = {{"vertices_evaluated", r.vertices_evaluated},
                   {"vertices_beyond_max", r.vertices_beyond_max},
                   {"accuracy_mean_m", Number(r.accuracy_mean_m)},
                   {"accuracy_median_m", Number(r.accuracy_median_m)},
                   {"accuracy_p90_m", Number(r.accuracy_p90_m)},
                   {"precision", Number(r.precision)},
                   {"gt_samples", r.gt_samples},
                   {"gt_samples_beyond_max", r.gt_samples_beyond_max},
                   {"gt_area_m2", r.gt_area_m2},
                   {"completeness", Number(r.completeness)},
                   {"completeness_mean_m", Number(r.completeness_mean_m)},
                   {"completeness_median_m", Number(r.completeness_median_m)},
                   {"f_score", Number(r.f_score)}};
    j["seconds"] = {{"read", read_s}, {"evaluate", r.seconds}};
    if (!args.json_out.empty()) WriteTextFileAtomic(args.json_out, j.dump(2) + "\n");
    return j;
}

std::string FormatEvalMesh(const nlohmann::json& eval) {
    const nlohmann::json& r = eval.at("result");
    const nlohmann::json& o = eval.at("options");
    const std::string tau_mm = Fixed(o.at("threshold_m"), 1e3, 1);
    std::ostringstream os;
    os << "mesh          " << eval.at("mesh").at("path").get<std::string>() << " ("
       << eval.at("mesh").at("vertices") << " vertices, " << eval.at("mesh").at("triangles")
       << " triangles)\n";
    os << "ground truth  " << eval.at("gt").at("path").get<std::string>() << " ("
       << eval.at("gt").at("vertices") << " vertices, " << eval.at("gt").at("triangles")
       << " triangles)\n";
    os << "accuracy      mean " << Fixed(r.at("accuracy_mean_m"), 1e3, 2) << " mm, median "
       << Fixed(r.at("accuracy_median_m"), 1e3, 2) << " mm, p90 "
       << Fixed(r.at("accuracy_p90_m"), 1e3, 2) << " mm over " << r.at("vertices_evaluated")
       << " vertices\n";
    os << "completeness  " << Fixed(r.at("completeness"), 100, 2) << " % within " << tau_mm
       << " mm; mean " << Fixed(r.at("completeness_mean_m"), 1e3, 2) << " mm, median "
       << Fixed(r.at("completeness_median_m"), 1e3, 2) << " mm over " << r.at("gt_samples")
       << " GT samples (" << Fixed(r.at("gt_area_m2"), 1, 3) << " m^2)\n";
    os << "precision     " << Fixed(r.at("precision"), 100, 2) << " % within " << tau_mm << " mm\n";
    os << "F-score       " << Fixed(r.at("f_score"), 100, 2) << " %\n";
    const auto beyond_v = r.at("vertices_beyond_max").get<std::size_t>();
    const auto beyond_s = r.at("gt_samples_beyond_max").get<std::size_t>();
    if (beyond_v + beyond_s > 0) {
        os << "note          " << beyond_v << " vertices and " << beyond_s
           << " GT samples lie beyond --max-distance " << Fixed(o.at("max_distance_m"), 1, 3)
           << " m; their distances count as that (the means are lower bounds)\n";
    }
    return os.str();
}

void RegisterEvalCommands(CLI::App& eval, CommandSet& set) {
    auto args = std::make_shared<EvalMeshArgs>();
    auto* cmd = eval.add_subcommand(
            "mesh", "Mesh accuracy (vertex to GT surface) and completeness (GT to mesh)");
    cmd->add_option("MESH", args->mesh_path, "Reconstructed mesh (PLY)")->required();
    cmd->add_option("GT", args->gt_path, "Ground-truth mesh (PLY, same world frame)")->required();
    cmd->add_option("--threshold", args->options.threshold_m,
                    "Inlier distance for precision and completeness, metres")
            ->capture_default_str();
    cmd->add_option("--spacing", args->options.sample_spacing_m,
                    "GT surface sample spacing, metres")
            ->capture_default_str();
    cmd->add_option("--max-distance", args->options.max_distance_m, "Search radius, metres")
            ->capture_default_str();
    cmd->add_flag("--crop", args->options.crop_to_mesh,
                  "Only GT samples inside the mesh's bounding box (+ --crop-margin)");
    cmd->add_option("--crop-margin", args->options.crop_margin_m, "Crop box dilation, metres")
            ->capture_default_str();
    cmd->add_option("--json", args->json_out, "Also write the result as JSON to this file");
    set.Add(cmd, [args] {
        std::cout << FormatEvalMesh(RunEvalMesh(*args));
        return 0;
    });
}

}  // namespace vantage::apps
