// `vantage report RUN_DIR`: one self-contained report.html of a run folder (the main job's
// out/default): every number read from the run's own JSON files, images embedded as PNG data
// URIs, plots as inline SVG, and the machine context.
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <optional>
#include <memory>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "apps/cli.h"
#include "apps/commands.h"
#include "apps/depth_command.h"
#include "datasets/image_io.h"

namespace vantage::apps {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

std::string Escape(const std::string& s) {
    std::string o;
    for (const char c : s) {
        switch (c) {
            case '<': o += "&lt;"; break;
            case '>': o += "&gt;"; break;
            case '&': o += "&amp;"; break;
            case '"': o += "&quot;"; break;
            default: o += c;
        }
    }
    return o;
}

std::string Base64(const std::vector<uchar>& data) {
    static const char* k = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    std::string out;
    out.reserve((data.size() + 2) / 3 * 4);
    for (std::size_t i = 0; i < data.size(); i += 3) {
        const unsigned b0 = data[i], b1 = i + 1 < data.size() ? data[i + 1] : 0,
                       b2 = i + 2 < data.size() ? data[i + 2] : 0;
        out += k[b0 >> 2];
        out += k[((b0 & 3) << 4) | (b1 >> 4)];
        out += i + 1 < data.size() ? k[((b1 & 15) << 2) | (b2 >> 6)] : '=';
        out += i + 2 < data.size() ? k[b2 & 63] : '=';
    }
    return out;
}

/// An <img> with the image embedded as a PNG data URI, scaled to at most max_w pixels wide.
std::string ImgTag(const cv::Mat& bgr, const std::string& caption, int max_w = 320) {
    cv::Mat shown = bgr;
    if (bgr.cols > max_w) {
        cv::resize(bgr, shown, cv::Size(max_w, bgr.rows * max_w / bgr.cols), 0, 0, cv::INTER_AREA);
    }
    std::vector<uchar> png;
    cv::imencode(".png", shown, png);
    return "<figure><img alt=\"" + Escape(caption) + "\" src=\"data:image/png;base64," + Base64(png) +
           "\"><figcaption>" + Escape(caption) + "</figcaption></figure>";
}

/// Depth (metres, 0 invalid) as a colour map over [lo, hi]; invalid pixels black.
cv::Mat ColorizeDepth(const DepthImage& d, float lo, float hi) {
    cv::Mat u8(d.size(), CV_8UC1);
    for (int v = 0; v < d.rows; ++v) {
        for (int u = 0; u < d.cols; ++u) {
            const float x = d(v, u);
            u8.at<uchar>(v, u) = x > 0 ? static_cast<uchar>(std::clamp(255.f * (x - lo) / (hi - lo), 1.f, 255.f)) : 0;
        }
    }
    cv::Mat c;
    cv::applyColorMap(u8, c, cv::COLORMAP_TURBO);
    c.setTo(cv::Scalar(0, 0, 0), u8 == 0);
    return c;
}

std::optional<json> ReadJson(const fs::path& p) {
    std::ifstream in(p);
    if (!in) return std::nullopt;
    try {
        return json::parse(in);
    } catch (const json::exception&) {
        return std::nullopt;
    }
}

std::string Num(const json& v, int precision = 3, double scale = 1.0) {
    if (!v.is_number()) return "-";
    std::ostringstream os;
    os << std::setprecision(precision) << v.get<double>() * scale;
    return os.str();
}

/// A horizontal bar chart as inline SVG.
std::string BarChart(const std::string& title, const std::vector<std::pair<std::string, double>>& bars,
                     const std::string& unit) {
    double hi = 0;
    for (const auto& b : bars) hi = std::max(hi, b.second);
    if (!(hi > 0)) hi = 1;
    // The label column fits the longest label (about 7 px a character at font-size 12).
    std::size_t longest = 0;
    for (const auto& b : bars) longest = std::max(longest, b.first.size());
    const int row = 26, left = std::max(110, 7 * static_cast<int>(longest) + 10), width = 260,
              h = row * static_cast<int>(bars.size()) + 30;
    std::ostringstream os;
    os << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << left + width + 90 << "\" height=\"" << h
       << "\" role=\"img\"><title>" << Escape(title) << "</title><text x=\"0\" y=\"16\" font-size=\"13\" "
       << "font-weight=\"bold\">" << Escape(title) << "</text>";
    for (std::size_t i = 0; i < bars.size(); ++i) {
        const int y = 24 + row * static_cast<int>(i);
        const double w = width * bars[i].second / hi;
        os << "<text x=\"0\" y=\"" << y + 15 << "\" font-size=\"12\">" << Escape(bars[i].first) << "</text>"
           << "<rect x=\"" << left << "\" y=\"" << y << "\" width=\"" << std::max(1.0, w) << "\" height=\"18\" "
           << "fill=\"#4a7ebb\"/><text x=\"" << left + w + 6 << "\" y=\"" << y + 14 << "\" font-size=\"12\">"
           << std::setprecision(3) << bars[i].second << " " << Escape(unit) << "</text>";
    }
    os << "</svg>";
    return os.str();
}

/// Ticks of a linear axis over [lo, hi]: about n steps of 1, 2 or 5 times a power of ten.
std::vector<double> LinearTicks(double lo, double hi, int n) {
    const double raw = (hi - lo) / n;
    const double p = std::pow(10.0, std::floor(std::log10(raw)));
    const double step = raw / p < 1.5 ? p : raw / p < 3.5 ? 2 * p : raw / p < 7.5 ? 5 * p : 10 * p;
    std::vector<double> t;
    for (double v = std::ceil(lo / step) * step; v <= hi + 1e-9 * step; v += step) t.push_back(v);
    return t;
}

/// Ticks of a log axis over [lo, hi] (lo > 0): 1, 2 and 5 times the powers of ten inside.
std::vector<double> LogTicks(double lo, double hi) {
    std::vector<double> t;
    for (int e = static_cast<int>(std::floor(std::log10(lo))); e <= std::ceil(std::log10(hi));
         ++e) {
        for (const double m : {1.0, 2.0, 5.0}) {
            const double v = m * std::pow(10.0, e);
            if (v >= lo * 0.999 && v <= hi * 1.001) t.push_back(v);
        }
    }
    return t;
}

std::string Short(double v) {
    std::ostringstream os;
    os << std::setprecision(3) << v;
    return os.str();
}

/// An x-y plot as inline SVG from a tradeoffs.json plot: {title, x_label, y_label, log_x,
/// series: [{name, peer, points: [{x, y, label}]}]}. vantage's series are solid lines with
/// round markers, peers dashed with square ones; each point carries its label (the swept value).
std::string XyPlot(const json& plot) {
    const bool log_x = plot.value("log_x", false);
    double x0 = INFINITY, x1 = -INFINITY, y0 = INFINITY, y1 = -INFINITY;
    for (const json& s : plot["series"]) {
        for (const json& p : s["points"]) {
            if (!p["x"].is_number() || !p["y"].is_number()) continue;
            const double x = p["x"].get<double>(), y = p["y"].get<double>();
            if (log_x && !(x > 0)) continue;
            x0 = std::min(x0, x), x1 = std::max(x1, x), y0 = std::min(y0, y), y1 = std::max(y1, y);
        }
    }
    if (!(x1 >= x0) || !(y1 >= y0)) return "";
    // Margins around the data: a factor on a log axis, a share of the range on a linear one.
    if (log_x) {
        x0 /= 1.25, x1 *= 1.25;
    } else {
        const double m = x1 > x0 ? 0.06 * (x1 - x0) : std::max(1.0, std::abs(x0) * 0.1);
        x0 -= m, x1 += m;
    }
    {
        const double m = y1 > y0 ? 0.08 * (y1 - y0) : std::max(1e-3, std::abs(y0) * 0.1);
        y0 -= m, y1 += m;
        if (y0 < 0 && y1 - m >= 0 && y0 + m >= 0) y0 = 0;
    }
    const int left = 64, top = 30, pw = 470, ph = 280, legend_w = 300;
    const int width = left + pw + 20 + legend_w, height = top + ph + 50;
    const auto X = [&](double x) {
        return left + pw * (log_x ? (std::log(x) - std::log(x0)) / (std::log(x1) - std::log(x0))
                                  : (x - x0) / (x1 - x0));
    };
    const auto Y = [&](double y) { return top + ph * (1.0 - (y - y0) / (y1 - y0)); };
    static const char* kColors[] = {"#1f5fa8", "#2e8b57", "#7b3fa0", "#c0392b",
                                    "#d35400", "#8e6c1f", "#555555", "#c71585"};
    const std::string title = plot.value("title", std::string());
    std::ostringstream os;
    os << std::fixed << std::setprecision(1);
    os << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << width << "\" height=\"" << height
       << "\" role=\"img\" class=\"xy\"><title>" << Escape(title)
       << "</title><text x=\"0\" y=\"16\" "
       << "font-size=\"13\" font-weight=\"bold\">" << Escape(title) << "</text><rect x=\"" << left
       << "\" y=\"" << top << "\" width=\"" << pw << "\" height=\"" << ph
       << "\" fill=\"none\" stroke=\"#888\"/>";
    for (const double t : log_x ? LogTicks(x0, x1) : LinearTicks(x0, x1, 6)) {
        os << "<line x1=\"" << X(t) << "\" y1=\"" << top << "\" x2=\"" << X(t) << "\" y2=\""
           << top + ph << "\" stroke=\"#e4e4e4\"/><text x=\"" << X(t) << "\" y=\"" << top + ph + 15
           << "\" font-size=\"11\" text-anchor=\"middle\">" << Short(t) << "</text>";
    }
    for (const double t : LinearTicks(y0, y1, 5)) {
        os << "<line x1=\"" << left << "\" y1=\"" << Y(t) << "\" x2=\"" << left + pw << "\" y2=\""
           << Y(t) << "\" stroke=\"#e4e4e4\"/><text x=\"" << left - 5 << "\" y=\"" << Y(t) + 4
           << "\" font-size=\"11\" text-anchor=\"end\">" << Short(t) << "</text>";
    }
    os << "<text x=\"" << left + pw / 2 << "\" y=\"" << height - 8 << "\" font-size=\"12\" "
       << "text-anchor=\"middle\">" << Escape(plot.value("x_label", std::string()))
       << (log_x ? " (log scale)" : "") << "</text><text transform=\"translate(14," << top + ph / 2
       << ") rotate(-90)\" font-size=\"12\" text-anchor=\"middle\">"
       << Escape(plot.value("y_label", std::string())) << "</text>";
    // Point labels are left out where they would overlap one already placed.
    std::vector<std::pair<double, double>> placed;
    const auto free_at = [&](double x, double y, std::size_t chars) {
        for (const auto& [px, py] : placed) {
            if (std::abs(py - y) < 10 && x < px + 6.0 * chars && px < x + 6.0 * chars) return false;
        }
        return true;
    };
    int k = 0;
    for (const json& s : plot["series"]) {
        const std::string color = kColors[k % 8];
        const bool peer = s.value("peer", false);
        std::ostringstream line;
        int n = 0;
        for (const json& p : s["points"]) {
            if (!p["x"].is_number() || !p["y"].is_number() ||
                (log_x && !(p["x"].get<double>() > 0)))
                continue;
            line << (n++ ? " " : "") << X(p["x"].get<double>()) << "," << Y(p["y"].get<double>());
        }
        if (n > 1) {
            os << "<polyline points=\"" << line.str() << "\" fill=\"none\" stroke=\"" << color
               << "\" stroke-width=\"1.6\"" << (peer ? " stroke-dasharray=\"5,3\"" : "") << "/>";
        }
        for (const json& p : s["points"]) {
            if (!p["x"].is_number() || !p["y"].is_number() ||
                (log_x && !(p["x"].get<double>() > 0)))
                continue;
            const double px = X(p["x"].get<double>()), py = Y(p["y"].get<double>());
            if (peer) {
                os << "<rect x=\"" << px - 4 << "\" y=\"" << py - 4
                   << "\" width=\"8\" height=\"8\" fill=\"" << color << "\"/>";
            } else {
                os << "<circle cx=\"" << px << "\" cy=\"" << py << "\" r=\"3.5\" fill=\"" << color
                   << "\"/>";
            }
            const std::string label = p.value("label", std::string());
            if (!label.empty() && s["points"].size() > 1 && free_at(px + 5, py - 5, label.size())) {
                placed.emplace_back(px + 5, py - 5);
                os << "<text x=\"" << px + 5 << "\" y=\"" << py - 5 << "\" font-size=\"10\" fill=\""
                   << color << "\">" << Escape(label) << "</text>";
            }
        }
        const int ly = top + 8 + 18 * k;
        const int lx = left + pw + 20;
        os << "<line x1=\"" << lx << "\" y1=\"" << ly << "\" x2=\"" << lx + 22 << "\" y2=\"" << ly
           << "\" stroke=\"" << color << "\" stroke-width=\"2\""
           << (peer ? " stroke-dasharray=\"5,3\"" : "") << "/><text x=\"" << lx + 28 << "\" y=\""
           << ly + 4 << "\" font-size=\"11\">"
           << Escape(s.value("name", std::string()) + (peer ? " (peer)" : "")) << "</text>";
        ++k;
    }
    os << "</svg>";
    return os.str();
}

std::string CpuModel() {
    std::ifstream in("/proc/cpuinfo");
    std::string line;
    while (std::getline(in, line)) {
        if (line.rfind("model name", 0) == 0) {
            const auto c = line.find(':');
            if (c != std::string::npos) return line.substr(c + 2);
        }
    }
    return "unknown";
}

/// What a section shows in place of results that need ground truth the run's dataset lacks.
std::string NotAvailable(const std::string& what, const std::string& why) {
    return "<p class=\"na\">" + Escape(what) + ": not available for this dataset (" + Escape(why) +
           ").</p>";
}

}  // namespace

/// Returns the report's path and what it holds.
json RunReport(const ReportArgs& a) {
    const fs::path run(a.run_dir);
    VANTAGE_CHECK_ARG(fs::is_directory(run), "report: " << a.run_dir << " is not a folder");
    std::ostringstream html, body;
    std::size_t images = 0, tables = 0, plots = 0;
    html << "<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>vantage report</title>"
         << "<style>body{font-family:sans-serif;margin:24px;max-width:1400px}table{border-collapse:collapse;"
         << "margin:8px 0}td,th{border:1px solid #bbb;padding:3px 8px;text-align:right}th{background:#eee}"
         << "td:first-child,th:first-child{text-align:left}figure{display:inline-block;margin:4px;"
         << "vertical-align:top}figcaption{font-size:12px;text-align:center}img{display:block}"
         << "</style></head><body>";
    const std::time_t now = std::time(nullptr);
    char when[64];
    std::strftime(when, sizeof when, "%Y-%m-%d %H:%M:%S UTC", std::gmtime(&now));
    body << "<h1>vantage report</h1><p>Run folder <code>" << Escape(fs::absolute(run).string())
         << "</code>. Every number below is read from this run's own output files.</p>";
    body << "<h2>Machine</h2><table><tr><th>item</th><th>value</th></tr><tr><td>CPU</td><td>"
         << Escape(CpuModel()) << "</td></tr><tr><td>hardware threads</td><td>"
         << std::thread::hardware_concurrency() << "</td></tr><tr><td>build type</td><td>" << BuildType()
         << "</td></tr><tr><td>git revision</td><td>" << BuildRevision() << "</td></tr><tr><td>report written</td><td>"
         << when << "</td></tr></table>";
    ++tables;
    // A `vantage demo` run on a dataset names the stages it skipped for want of ground truth.
    const std::optional<json> demo = ReadJson(run / "demo.json");
    const json skipped =
        demo && demo->is_object() ? demo->value("skipped_stages", json::object()) : json::object();
    const auto skip_reason = [&](const char* stage) {
        return skipped.is_object() && skipped.contains(stage) && skipped.at(stage).is_string()
                   ? skipped.at(stage).get<std::string>()
                   : std::string();
    };

    // Scene and reconstruction.
    if (const auto rec = ReadJson(run / "reconstruction" / "summary.json")) {
        body << "<h2>Reconstruction</h2><table><tr><th>quantity</th><th>value</th></tr>";
        const auto row = [&](const std::string& k, const std::string& v) {
            body << "<tr><td>" << Escape(k) << "</td><td>" << Escape(v) << "</td></tr>";
        };
        row("frames fused", Num((*rec)["frames_fused"], 6));
        row("voxel size (m)", Num((*rec)["options"]["voxel_size_m"]));
        row("leaves / active voxels", Num((*rec)["leaves"], 7) + " / " + Num((*rec)["active_voxels"], 9));
        row("grid memory (MB)", Num((*rec)["grid_bytes"], 4, 1e-6));
        row("integrate ms per frame (median / p90)",
            Num((*rec)["integrate_ms"]["median"]) + " / " + Num((*rec)["integrate_ms"]["p90"]));
        row("marching cubes (s)", Num((*rec)["mesh_seconds"]));
        row("triangles", Num((*rec)["mesh"]["triangles"], 8));
        if (const auto ev = ReadJson(run / "mesh_eval.json"); ev && ev->contains("result")) {
            const json& r = (*ev)["result"];
            row("mesh accuracy vs GT, median / p90 (mm)",
                Num(r["accuracy_median_m"], 3, 1e3) + " / " + Num(r["accuracy_p90_m"], 3, 1e3));
            row("completeness (GT within threshold)", Num(r["completeness"]));
        } else if (!skip_reason("eval mesh").empty()) {
            row("mesh accuracy vs GT", "not available for this dataset");
        }
        body << "</table>";
        if (!skip_reason("eval mesh").empty()) {
            body << NotAvailable("Mesh accuracy and completeness", skip_reason("eval mesh"));
        }
        ++tables;
    }

    // Depth protocols.
    std::vector<std::string> protocols;
    for (const char* p : {"single", "integrated", "carved"}) {
        if (fs::exists(run / "depth" / p / "summary.json")) protocols.push_back(p);
    }
    if (!protocols.empty()) {
        body << "<h2>Depth protocols</h2><p>Depth maps aligned to the colour frames (thesis 4.3, "
                "5.1): single-frame, integrated (raycast of the TSDF fused so far) and carved. "
                "Accuracy over pixels valid in both map and ground truth; the RMSE is over all of "
                "them, so the few large errors (the &gt;2 cm share) dominate it.</p><table><tr>"
                "<th>protocol</th><th>frames</th><th>completeness</th><th>median |err| mm</th>"
                "<th>p90 mm</th><th>RMSE mm</th><th>&gt;2 cm</th>"
                "<th>fuse ms</th><th>depth ms</th><th>frames/s</th></tr>";
        std::vector<std::pair<std::string, double>> complete, err;
        for (const auto& p : protocols) {
            const json j = *ReadJson(run / "depth" / p / "summary.json");
            const json& acc = j["accuracy"];
            body << "<tr><td>" << p << "</td><td>" << Num(j["frames"], 6) << "</td><td>"
                 << Num(j["completeness"]["mean"]) << "</td><td>"
                 << (acc.is_object() ? Num(acc["median_abs_m"], 3, 1e3) : "-") << "</td><td>"
                 << (acc.is_object() ? Num(acc["p90_abs_m"], 3, 1e3) : "-") << "</td><td>"
                 << (acc.is_object() ? Num(acc.value("rmse_m", json()), 4, 1e3) : "-")
                 << "</td><td>" << (acc.is_object() ? Num(acc["frac_over_2cm"]) : "-")
                 << "</td><td>" << Num(j["timing_ms"]["fuse"]["median"]) << "</td><td>"
                 << Num(j["timing_ms"]["depth"]["median"]) << "</td><td>"
                 << Num(j["timing_ms"]["frames_per_second"]) << "</td></tr>";
            complete.emplace_back(p, j["completeness"]["mean"].get<double>());
            if (acc.is_object()) err.emplace_back(p, 1e3 * acc["median_abs_m"].get<double>());
        }
        body << "</table>";
        ++tables;
        if (err.empty()) body << NotAvailable("Depth accuracy", "no ground-truth depth");
        body << BarChart("Completeness (valid fraction)", complete, "") << " ";
        ++plots;
        if (!err.empty()) {
            body << BarChart("Median depth error", err, "mm");
            ++plots;
        }
        // A figure row: the middle output frame of every protocol, with its colour and GT.
        const fs::path first = run / "depth" / protocols.front();
        const std::vector<DepthIndexRow> rows = fs::exists(first / "index.txt")
                                                    ? ReadDepthIndex(first.string())
                                                    : std::vector<DepthIndexRow>();
        if (!rows.empty()) {
            const std::string& t = rows[rows.size() / 2].t;
            const std::string& rgb = rows[rows.size() / 2].color_file;
            body << "<h3>Frame " << Escape(t) << "</h3><div>";
            if (fs::exists(rgb)) {
                body << ImgTag(ReadColorImage(rgb), "colour");
                ++images;
            }
            for (const auto& p : protocols) {
                const fs::path f = run / "depth" / p / "depth" / (t + ".png");
                if (!fs::exists(f)) continue;
                DepthEncoding enc;
                enc.kind = DepthEncoding::Kind::kScaled;
                enc.units_per_m = 1000.0;
                body << ImgTag(ColorizeDepth(ReadDepthImage(f.string(), enc), 0.5f, 4.5f), p + " depth (0.5-4.5 m)");
                ++images;
            }
            const fs::path gt = run / "scene" / "depth_gt" / (t + ".tiff");
            if (fs::exists(gt)) {
                DepthEncoding enc;
                enc.kind = DepthEncoding::Kind::kFloatMeters;
                body << ImgTag(ColorizeDepth(ReadDepthImage(gt.string(), enc), 0.5f, 4.5f), "ground truth");
                ++images;
            }
            body << "</div>";
        }
    }

    // Virtual views scored against the exact view from the eye (built-in scene, `vantage demo`).
    std::vector<fs::path> scored;
    for (const auto& e : fs::directory_iterator(run)) {
        if (e.is_directory() && fs::exists(e.path() / "view_eval.json")) scored.push_back(e.path());
    }
    std::sort(scored.begin(), scored.end());
    if (!scored.empty()) {
        body << "<h2>Views against the exact eye view</h2><p>Each virtual view against the view from "
                "the eye rendered by the built-in scene's exact ray caster; the baseline is the exact "
                "camera image shown on the screen unchanged (what the tablet shows without vantage). "
                "Medians over frames; disoccluded = pixels that the warp left as holes.</p><table><tr>"
                "<th>views</th><th>frames</th><th>PSNR dB</th><th>SSIM</th><th>PSNR disoccluded dB</th>"
                "<th>camera image PSNR dB</th><th>camera image SSIM</th><th>camera image PSNR disoccluded dB</th></tr>";
        std::vector<std::pair<std::string, double>> bars;
        for (const auto& dir : scored) {
            const json j = *ReadJson(dir / "view_eval.json");
            const json& v = j["vantage"];
            const json cam = j.contains("camera_image") ? j["camera_image"] : json::object();
            const std::string name = dir.filename().string();
            body << "<tr><td>" << Escape(name) << "</td><td>" << Num(j["frames"], 6) << "</td><td>"
                 << Num(v["psnr_db_median"], 4) << "</td><td>" << Num(v["ssim_median"]) << "</td><td>"
                 << Num(v["psnr_disoccluded_db_median"], 4) << "</td><td>" << Num(cam.value("psnr_db_median", json()), 4)
                 << "</td><td>" << Num(cam.value("ssim_median", json())) << "</td><td>"
                 << Num(cam.value("psnr_disoccluded_db_median", json()), 4) << "</td></tr>";
            if (v["psnr_db_median"].is_number()) bars.emplace_back(name, v["psnr_db_median"].get<double>());
            if (cam.value("psnr_db_median", json()).is_number()) {
                bars.emplace_back(name + " camera", cam["psnr_db_median"].get<double>());
            }
        }
        body << "</table>";
        ++tables;
        if (!bars.empty()) {
            body << BarChart("PSNR against the exact eye view", bars, "dB");
            ++plots;
        }
    } else if (!skip_reason("view scores").empty()) {
        body << "<h2>Views against the exact eye view</h2>"
             << NotAvailable("Scores against the exact eye view", skip_reason("view scores"));
    }

    // Held-out views (thesis 5.2, Figures 5.5 and 5.6): frame i rendered into frame i-2.
    {
        std::string rows;
        std::vector<std::pair<std::string, double>> bars;
        for (const char* p : {"single", "integrated", "carved"}) {
            const auto j = ReadJson(run / (std::string("heldout_") + p) / "summary.json");
            if (!j || !j->contains("quality")) continue;
            const json& q = (*j)["quality"];
            rows += "<tr><td>" + std::string(p) + "</td><td>" + Num((*j)["frames"], 6) +
                    "</td><td>" + Num(q["psnr_overlap_db_median"], 4) + "</td><td>" +
                    Num(q.value("ssim_overlap_median", json())) + "</td><td>" +
                    Num(q.value("mae_overlap_median", json())) + "</td><td>" +
                    Num(q["psnr_all_db_median"], 4) + "</td><td>" +
                    Num((*j).value("frames_per_second", json::object()).value("wall", json()), 3) +
                    "</td></tr>";
            if (q["psnr_overlap_db_median"].is_number()) bars.emplace_back(p, q["psnr_overlap_db_median"].get<double>());
        }
        if (!rows.empty()) {
            body << "<h2>Held-out views: frame i rendered into frame i-2</h2><p>Thesis 5.2 "
                    "(Figures 5.5, 5.6): the colour of each output frame, with its depth under "
                    "each protocol, restored, warped and filled into the camera of the output "
                    "frame two earlier, against that real frame. Medians over frames; overlap = "
                    "pixels the warp covered. The difference images are "
                    "<code>heldout_*/stages/*_h_difference.png</code>. frames/s is the whole loop "
                    "per frame under the protocol (its depth map: fusion and raycast for "
                    "integrated and carved; restoration, warp, disocclusion, reading and "
                    "writing): the thesis's 2.8, 2.3 and 2.2 frames/s for single, integrated and "
                    "carved (5.1).</p><table><tr><th>depth</th><th>frames</th><th>PSNR overlap "
                    "dB</th><th>SSIM overlap</th><th>MAE overlap</th><th>PSNR all dB</th>"
                    "<th>frames/s</th></tr>"
                 << rows << "</table>";
            ++tables;
            body << BarChart("Held-out PSNR in the overlap", bars, "dB");
            ++plots;
        }
    }

    // Stage breakdown (thesis Figure 5.4: restoration 28 %, warping 8 %, disocclusion 64 %):
    // median per-frame times of the first view folder, and fusion and raycast of the integrated
    // protocol.
    std::vector<fs::path> view_dirs;
    for (const auto& e : fs::directory_iterator(run)) {
        if (e.is_directory() && e.path().filename().string().rfind("dibr_", 0) == 0) view_dirs.push_back(e.path());
    }
    std::sort(view_dirs.begin(), view_dirs.end());
    for (const auto& dir : view_dirs) {
        const std::string name = dir.filename().string();
        const auto j = ReadJson(dir / "summary.json");
        if (!j || !(*j)["timing_ms"].is_object()) continue;
        const json& t = (*j)["timing_ms"];
        const std::string view_size =
            (*j)["size"].is_array() ? " at " + (*j)["size"][0].dump() + "x" + (*j)["size"][1].dump() : "";
        std::vector<std::pair<std::string, double>> ms;
        for (const char* k : {"restore", "warp", "disocclusion"}) {
            if (t[k].is_object() && t[k]["median"].is_number()) ms.emplace_back(k + view_size, t[k]["median"].get<double>());
        }
        if (const auto d = ReadJson(run / "depth" / "integrated" / "summary.json")) {
            const json& dt = (*d)["timing_ms"];
            if (dt["fuse"].is_object()) ms.emplace_back("fusion (depth frame)", dt["fuse"]["median"].get<double>());
            const std::string at = (*d)["size"].is_array() ? " at " + (*d)["size"][0].dump() + "x" + (*d)["size"][1].dump() : "";
            if (dt["depth"].is_object()) ms.emplace_back("raycast" + at, dt["depth"]["median"].get<double>());
        }
        double dibr_total = 0, all_total = 0;
        for (std::size_t i = 0; i < ms.size(); ++i) {
            all_total += ms[i].second;
            if (i < 3) dibr_total += ms[i].second;
        }
        if (!(all_total > 0)) break;
        body << "<h2>Stage breakdown (" << Escape(name) << ")</h2><p>Median milliseconds per frame; the "
                "DIBR share is of restoration + warping + disocclusion (thesis Figure 5.4: 28 %, 8 %, "
                "64 %), the total share includes fusion and raycast of the integrated protocol.</p>"
                "<table><tr><th>stage</th><th>ms</th><th>share of DIBR</th><th>share of all</th></tr>";
        std::vector<std::pair<std::string, double>> bars;
        for (std::size_t i = 0; i < ms.size(); ++i) {
            body << "<tr><td>" << Escape(ms[i].first) << "</td><td>" << Num(json(ms[i].second)) << "</td><td>"
                 << (i < 3 && dibr_total > 0 ? Num(json(100 * ms[i].second / dibr_total)) + " %" : "-")
                 << "</td><td>" << Num(json(100 * ms[i].second / all_total)) << " %</td></tr>";
            bars.emplace_back(ms[i].first, 100 * ms[i].second / all_total);
        }
        body << "</table>" << BarChart("Share of the frame time", bars, "%");
        ++tables;
        ++plots;
        break;  // one folder is enough: the stages cost the same at every eye distance
    }

    // Run time against error (experiment 5): the sweeps of `vantage demo`, peers on the same
    // axes, and every point in a table.
    if (const auto tr = ReadJson(run / "tradeoffs" / "tradeoffs.json"); tr && tr->is_object()) {
        body << "<h2>Run time against error</h2><p>Sweeps of this run, peers on the same frames in "
                "the same run (<code>tradeoffs/</code>). Times depend on the machine above and on "
                "its load; compare them as ratios.</p>";
        for (const json& plot : tr->value("plots", json::array())) {
            const std::string svg = XyPlot(plot);
            if (svg.empty()) continue;
            body << "<div>" << svg << "</div>";
            ++plots;
            body << "<table><tr><th>series</th><th>point</th><th>"
                 << Escape(plot.value("x_label", std::string())) << "</th><th>"
                 << Escape(plot.value("y_label", std::string())) << "</th></tr>";
            for (const json& s : plot["series"]) {
                for (const json& p : s["points"]) {
                    body << "<tr><td>" << Escape(s.value("name", std::string())) << "</td><td>"
                         << Escape(p.value("label", std::string())) << "</td><td>" << Num(p["x"], 4)
                         << "</td><td>" << Num(p["y"], 4) << "</td></tr>";
                }
            }
            body << "</table>";
            ++tables;
            const json ratios = plot.value("ratios", json::array());
            if (ratios.is_array() && !ratios.empty()) {
                body << "<table><tr><th>ratio</th><th>at</th><th>value</th></tr>";
                for (const json& r : ratios) {
                    body << "<tr><td>" << Escape(r.value("what", std::string())) << "</td><td>"
                         << Escape(r.value("point", std::string())) << "</td><td>"
                         << Num(r.value("value", json()), 3) << "</td></tr>";
                }
                body << "</table>";
                ++tables;
            }
        }
        for (const json& n : tr->value("notes", json::array())) {
            if (n.is_string()) body << "<p class=\"na\">" << Escape(n.get<std::string>()) << "</p>";
        }
    }

    // Stage times of a `vantage demo` run.
    if (demo && demo->is_object() && demo->contains("stage_seconds") &&
        demo->at("stage_seconds").is_object()) {
        std::vector<std::pair<std::string, double>> bars;
        for (auto it = (*demo)["stage_seconds"].begin(); it != (*demo)["stage_seconds"].end(); ++it) {
            if (it->is_number()) bars.emplace_back(it.key(), it->get<double>());
        }
        body << "<h2>Stage times of the run</h2>" << BarChart("Wall time per stage", bars, "s");
        ++plots;
    }

    // Every other stage folder with a summary.json (virtual views and later stages): its numbers
    // and up to 8 of its images.
    std::vector<fs::path> others;
    for (const auto& e : fs::directory_iterator(run)) {
        const std::string name = e.path().filename().string();
        if (!e.is_directory() || name == "scene" || name == "depth" || name == "reconstruction" ||
            name == "tradeoffs") {
            continue;
        }
        if (fs::exists(e.path() / "summary.json")) others.push_back(e.path());
    }
    std::sort(others.begin(), others.end());
    for (const auto& dir : others) {
        const json j = *ReadJson(dir / "summary.json");
        body << "<h2>" << Escape(dir.filename().string()) << "</h2><table><tr><th>quantity</th><th>value</th></tr>";
        for (auto it = j.begin(); it != j.end(); ++it) {
            if (it->is_number()) {
                body << "<tr><td>" << Escape(it.key()) << "</td><td>" << Num(*it, 5) << "</td></tr>";
            } else if (it->is_object()) {
                for (auto jt = it->begin(); jt != it->end(); ++jt) {
                    if (jt->is_number()) {
                        body << "<tr><td>" << Escape(it.key() + "." + jt.key()) << "</td><td>" << Num(*jt, 5) << "</td></tr>";
                    }
                }
            }
        }
        body << "</table><div>";
        ++tables;
        // A view folder with its stages: the figure grid of its middle frame, every stage in
        // pipeline order and the view. Otherwise up to 8 of its images.
        std::vector<fs::path> pngs;
        const json frames = j.value("per_frame", json::array());
        if (fs::is_directory(dir / "stages") && frames.is_array() && !frames.empty() &&
            frames[frames.size() / 2].contains("t")) {
            const std::string t = frames[frames.size() / 2]["t"].get<std::string>();
            for (const auto& e : fs::directory_iterator(dir / "stages")) {
                const std::string name = e.path().filename().string();
                if (e.path().extension() == ".png" && name.rfind(t + "_", 0) == 0) {
                    pngs.push_back(e.path());
                }
            }
            std::sort(pngs.begin(), pngs.end());
            if (fs::exists(dir / "color" / (t + ".png"))) {
                pngs.push_back(dir / "color" / (t + ".png"));
            }
            body << "<h3>Frame " << Escape(t) << ", stage by stage</h3>";
        } else {
            for (const auto& e : fs::recursive_directory_iterator(dir)) {
                if (e.is_regular_file() && e.path().extension() == ".png") pngs.push_back(e.path());
            }
            std::sort(pngs.begin(), pngs.end());
        }
        const std::size_t step = std::max<std::size_t>(1, pngs.size() / 12);
        for (std::size_t i = 0; i < pngs.size() && i / step < 12; i += step) {
            cv::Mat m = cv::imread(pngs[i].string(), cv::IMREAD_UNCHANGED);
            if (m.empty()) continue;
            if (m.type() == CV_16UC1) {
                DepthImage d;
                m.convertTo(d, CV_32F, 1e-3);
                m = ColorizeDepth(d, 0.5f, 4.5f);
            } else if (m.channels() == 1) {
                cv::cvtColor(m, m, cv::COLOR_GRAY2BGR);
            } else if (m.channels() == 4) {
                cv::cvtColor(m, m, cv::COLOR_BGRA2BGR);
            }
            // A stage image is named by its stage ("t_c_restored_depth.png": "restored depth").
            std::string caption = fs::relative(pngs[i], dir).string();
            const std::string stem = pngs[i].stem().string();
            const std::size_t us = stem.find('_');
            if (pngs[i].parent_path().filename() == "stages" && us != std::string::npos &&
                stem.size() > us + 3 && stem[us + 2] == '_') {
                caption = stem.substr(us + 3);
                std::replace(caption.begin(), caption.end(), '_', ' ');
            } else if (pngs[i].parent_path().filename() == "color" &&
                       fs::is_directory(dir / "stages")) {
                caption = "the view";
            }
            body << ImgTag(m, caption);
            ++images;
        }
        body << "</div>";
    }
    // After load, the page records how many of its images decoded (checked by the browser test).
    html << body.str()
         << "<script>window.addEventListener('load',function(){var im=document.images,ok=0;"
            "for(var i=0;i<im.length;i++){if(im[i].complete&&im[i].naturalWidth>0)ok++;}"
            "document.body.setAttribute('data-images',im.length);"
            "document.body.setAttribute('data-images-ok',ok);});</script></body></html>\n";
    const std::string out = a.out.empty() ? (run / "report.html").string() : a.out;
    WriteTextFileAtomic(out, html.str());
    return {{"report", out}, {"images", images}, {"tables", tables}, {"plots", plots}};
}

void RegisterReportCommand(CLI::App& app, CommandSet& set) {
    auto args = std::make_shared<ReportArgs>();
    auto* cmd = app.add_subcommand("report", "Write RUN_DIR/report.html: tables, figures and plots of a run");
    cmd->add_option("RUN_DIR", args->run_dir, "A run folder (e.g. the main job's out/default)")->required();
    cmd->add_option("--out", args->out, "Report file (default RUN_DIR/report.html)");
    set.Add(cmd, [args] {
        const json j = RunReport(*args);
        std::cout << "report: " << j["report"].get<std::string>() << " (" << j["tables"] << " tables, "
                  << j["images"] << " images, " << j["plots"] << " plots)\n";
        return 0;
    });
}

}  // namespace vantage::apps
