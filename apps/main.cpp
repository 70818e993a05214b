// vantage: one binary, one subcommand per pipeline stage (colmap style).
// Exit codes: 0 success, 1 data error (vantage::Error), 2 usage error.
#include <cstdio>
#include <iostream>

#include <CLI/CLI.hpp>

#include "apps/commands.h"
#include "apps/reconstruct_command.h"
#include <sstream>

namespace {

using vantage::ReaderOptions;

/// Reader options every subcommand that takes a DATASET accepts.
void AddReaderOptions(CLI::App* cmd, ReaderOptions* r, std::string* format) {
    cmd->add_option("--format", *format,
                    "Dataset format: auto|tum|frames|redwood|replica|middlebury (aliases: icl, "
                    "7scenes, 3dmatch, open3d, nice-slam)")
            ->capture_default_str();
    cmd->add_option("--intrinsics", r->intrinsics_file,
                    "Intrinsics file overriding the folder's (Open3D .json or 3x3 text)")
            ->check(CLI::ExistingFile);
    cmd->add_option("--camera", r->tum_camera, "TUM intrinsics preset: auto|fr1|fr2|fr3|ros|icl")
            ->capture_default_str();
    cmd->add_option("--depth-scale", r->depth_scale,
                    "Stored depth units per metre (0 = the format's own: TUM 5000, mm 1000)")
            ->capture_default_str();
    cmd->add_option("--period", r->period_s,
                    "Nominal frame period in seconds for folders without timestamps")
            ->capture_default_str();
    cmd->add_option("--max-pose-gap", r->max_pose_gap_s,
                    "Largest trajectory gap (s) a pose may be interpolated across (0 = any)")
            ->capture_default_str();
    cmd->add_option("--disparity-scale", r->disparity_scale,
                    "Middlebury: stored value per pixel of disparity (2003 quarter: 4, "
                    "2005/2006 third: 3)")
            ->capture_default_str();
    cmd->add_option("--focal", r->focal_px, "Middlebury: focal length in pixels (0 = width)")
            ->capture_default_str();
    cmd->add_option("--baseline", r->baseline_m, "Middlebury: baseline of the GT pair, metres")
            ->capture_default_str();
}

int Usage(const std::string& message) {
    std::cerr << "vantage: usage error: " << message << "\n";
    return 2;
}

}  // namespace

int main(int argc, char** argv) {
    CLI::App app{"vantage: RGB-D video to the view through a tablet held as a window"};
    app.require_subcommand(1);
    app.set_version_flag("--version", "vantage 0.1.0");

    // synth
    vantage::apps::SynthArgs synth;
    auto* synth_cmd = app.add_subcommand("synth", "Write the built-in synthetic sequence (TUM format)");
    synth_cmd->add_option("--out", synth.out_dir, "Output folder")->required();
    synth_cmd->add_option("--frames", synth.options.num_color_frames, "Colour frames")
            ->capture_default_str();
    synth_cmd->add_option("--seed", synth.options.seed, "Random seed")->capture_default_str();
    std::string size;
    synth_cmd->add_option("--size", size, "Image size WxH (default 640x480)");
    synth_cmd->add_option("--color-hz", synth.options.color_hz, "Colour frame rate")
            ->capture_default_str();
    synth_cmd->add_option("--depth-hz", synth.options.depth_hz, "Depth frame rate")
            ->capture_default_str();
    synth_cmd->add_option("--depth-delay", synth.options.depth_delay_s,
                          "Depth capture delay after colour, seconds")
            ->capture_default_str();
    bool no_noise = false;
    synth_cmd->add_flag("--no-noise", no_noise, "Measured depth = exact depth (sensor model off)");
    synth_cmd->add_flag("--overwrite", synth.overwrite, "Replace an existing output folder");

    // info
    vantage::apps::InfoArgs info;
    std::string info_format = "auto";
    auto* info_cmd = app.add_subcommand("info", "Describe a dataset: format, counts, calibration, "
                                                "depth, synchronization, poses");
    info_cmd->add_option("DATASET", info.dataset, "Dataset folder")->required();
    AddReaderOptions(info_cmd, &info.reader, &info_format);
    info_cmd->add_option("--max-dt", info.max_dt_s, "Association window, seconds")
            ->capture_default_str();
    info_cmd->add_option("--sample-frames", info.sample_frames,
                         "Depth frames read for the statistics")
            ->capture_default_str();
    info_cmd->add_option("--json", info.json_out, "Also write the facts as JSON to this file");

    // reconstruct
    vantage::apps::ReconstructArgs rec;
    std::string rec_format = "auto", rec_weighting = "constant";
    bool rec_no_color = false;
    auto* rec_cmd = app.add_subcommand("reconstruct", "Fuse depth frames into a TSDF and mesh it");
    rec_cmd->add_option("DATASET", rec.dataset, "Dataset folder")->required();
    rec_cmd->add_option("--out", rec.out_dir, "Output folder (mesh.ply, tsdf.vdb, summary.json)")
            ->required();
    AddReaderOptions(rec_cmd, &rec.reader, &rec_format);
    rec_cmd->add_option("--voxel-size", rec.fusion.voxel_size_m, "Voxel size, metres")
            ->capture_default_str();
    rec_cmd->add_option("--trunc-voxels", rec.fusion.trunc_voxels, "Truncation, voxels")
            ->capture_default_str();
    rec_cmd->add_flag("--carve", rec.fusion.carve, "Space carving: clear existing free space");
    rec_cmd->add_flag("--no-color", rec_no_color, "Do not fuse colour");
    rec_cmd->add_option("--max-frames", rec.max_frames, "Depth frames to fuse (0 = all)")
            ->capture_default_str();
    rec_cmd->add_option("--stride", rec.stride, "Fuse every K-th depth frame")
            ->capture_default_str();
    rec_cmd->add_option("--depth-min", rec.fusion.depth_min_m, "Nearest depth used, metres")
            ->capture_default_str();
    rec_cmd->add_option("--depth-max", rec.fusion.depth_max_m, "Farthest depth used, metres")
            ->capture_default_str();
    rec_cmd->add_option("--weighting", rec_weighting, "constant|linear (fall-off behind surface)")
            ->capture_default_str();
    rec_cmd->add_option("--max-weight", rec.fusion.max_weight, "Weight cap (0 = none)")
            ->capture_default_str();
    rec_cmd->add_option("--min-weight", rec.fusion.min_weight,
                        "Voxels with weight <= this are not meshed")
            ->capture_default_str();
    rec_cmd->add_option("--progress-every", rec.progress_every,
                        "Without a terminal: one progress line per N frames")
            ->capture_default_str();
    rec_cmd->add_flag("--overwrite", rec.overwrite, "Replace existing outputs");
    rec_cmd->add_flag("--quiet", rec.quiet, "No progress output");

    // eval
    auto* eval_cmd = app.add_subcommand("eval", "Evaluate outputs against ground truth");
    eval_cmd->require_subcommand(1);
    vantage::apps::EvalMeshArgs evm;
    auto* evm_cmd = eval_cmd->add_subcommand(
            "mesh", "Mesh accuracy (vertex to GT surface) and completeness (GT to mesh)");
    evm_cmd->add_option("MESH", evm.mesh_path, "Reconstructed mesh (PLY)")->required();
    evm_cmd->add_option("GT", evm.gt_path, "Ground-truth mesh (PLY, same world frame)")->required();
    evm_cmd->add_option("--threshold", evm.options.threshold_m,
                        "Inlier distance for precision and completeness, metres")
            ->capture_default_str();
    evm_cmd->add_option("--spacing", evm.options.sample_spacing_m,
                        "GT surface sample spacing, metres")
            ->capture_default_str();
    evm_cmd->add_option("--max-distance", evm.options.max_distance_m, "Search radius, metres")
            ->capture_default_str();
    evm_cmd->add_flag("--crop", evm.options.crop_to_mesh,
                      "Only GT samples inside the mesh's bounding box (+ --crop-margin)");
    evm_cmd->add_option("--crop-margin", evm.options.crop_margin_m, "Crop box dilation, metres")
            ->capture_default_str();
    evm_cmd->add_option("--json", evm.json_out, "Also write the result as JSON to this file");

    try {
        app.parse(argc, argv);
    } catch (const CLI::CallForHelp& e) {
        return app.exit(e);
    } catch (const CLI::CallForAllHelp& e) {
        return app.exit(e);
    } catch (const CLI::CallForVersion& e) {
        return app.exit(e);
    } catch (const CLI::ParseError& e) {
        app.exit(e);
        return 2;
    }

    try {
        if (*synth_cmd) {
            if (!size.empty()) {
                int w = 0, h = 0;
                char x = 0;
                std::istringstream is(size);
                if (!(is >> w >> x >> h) || x != 'x' || !is.eof()) {
                    return Usage("--size must be WxH, e.g. 640x480, not '" + size + "'");
                }
                synth.options.width = w;
                synth.options.height = h;
            }
            if (no_noise) synth.options.sensor.enabled = false;
            const auto s = vantage::apps::RunSynth(synth);
            std::cout << "wrote " << s["color_frames"] << " colour and " << s["depth_frames"]
                      << " depth frames to " << synth.out_dir << "\n";
        } else if (*rec_cmd) {
            rec.reader.format = vantage::ParseDatasetFormat(rec_format);
            rec.fusion.weighting = vantage::ParseWeighting(rec_weighting);
            rec.fusion.integrate_color = !rec_no_color;
            const auto j = vantage::apps::RunReconstruct(rec);
            std::cout << "fused " << j["frames_fused"] << " frames into " << j["leaves"]
                      << " leaves (" << j["active_voxels"] << " voxels, "
                      << j["grid_bytes"].get<double>() / 1e6 << " MB); integrate median "
                      << j["integrate_ms"]["median"].get<double>() << " ms, p90 "
                      << j["integrate_ms"]["p90"].get<double>() << " ms; mesh "
                      << j["mesh"]["triangles"] << " triangles in " << j["mesh_seconds"].get<double>()
                      << " s -> " << rec.out_dir << "\n";
        } else if (*evm_cmd) {
            std::cout << vantage::apps::FormatEvalMesh(vantage::apps::RunEvalMesh(evm));
        } else if (*info_cmd) {
            info.reader.format = vantage::ParseDatasetFormat(info_format);
            const auto j = vantage::apps::RunInfo(info);
            std::cout << vantage::apps::FormatInfo(j);
            if (!info.json_out.empty()) {
                vantage::WriteTextFileAtomic(info.json_out, j.dump(2) + "\n");
            }
        }
    } catch (const vantage::InvalidArgument& e) {
        return Usage(e.what());
    } catch (const vantage::Error& e) {
        std::cerr << "vantage: error: " << e.what() << "\n";
        return 1;
    } catch (const std::exception& e) {  // e.g. cv::Exception from a decoder, std::bad_alloc
        std::cerr << "vantage: error: " << e.what() << "\n";
        return 1;
    }
    return 0;
}
