// `vantage report` on a hand-made run folder: the run-time-against-error plots are drawn from
// tradeoffs/tradeoffs.json where the axes put them (log x, linear y), peers apart from
// vantage's series, every point in a table, and a plot without drawable points left out.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>
#include <string>
#include <vector>

#include "apps/commands.h"
#include "tests/support/temp_dir.h"

namespace vantage::apps {
namespace {

using nlohmann::json;

std::string ReadAll(const std::string& path) {
    std::ifstream in(path);
    return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

/// The numbers of one attribute over every element of a tag in an SVG fragment.
std::vector<double> Attr(const std::string& svg, const std::string& tag, const std::string& attr) {
    std::vector<double> v;
    const std::regex re("<" + tag + " [^>]*\\b" + attr + "=\"([-0-9.]+)\"");
    for (auto it = std::sregex_iterator(svg.begin(), svg.end(), re); it != std::sregex_iterator();
         ++it) {
        v.push_back(std::stod((*it)[1]));
    }
    return v;
}

json Series(const std::string& name, bool peer, const std::vector<std::array<double, 2>>& xy) {
    json pts = json::array();
    for (const auto& p : xy)
        pts.push_back({{"x", p[0]}, {"y", p[1]}, {"label", "p" + std::to_string(pts.size())}});
    return {{"name", name}, {"peer", peer}, {"points", pts}};
}

TEST(Report, DrawsTheTradeoffPlotsWhereTheAxesPutThem) {
    vantage::testing::TempDir dir;
    std::filesystem::create_directories(dir.path() / "tradeoffs");
    // x = 1, 10, 100 on a log axis: 10 is in the middle; y = 0, 5, 10 on a linear one.
    const json plots =
        json::array({{{"title", "first plot"},
                      {"x_label", "ms"},
                      {"y_label", "error mm"},
                      {"log_x", true},
                      {"series", json::array({Series("ours", false, {{1, 0}, {10, 5}, {100, 10}}),
                                              Series("their fill", true, {{10, 5}})})}},
                     {{"title", "nothing to draw"},
                      {"log_x", true},
                      {"series", json::array({Series("bad", false, {{0, 1}, {-1, 2}})})}}});
    vantage::testing::WriteFile(
        dir.file("tradeoffs/tradeoffs.json"),
        json({{"plots", plots}, {"notes", {"a note of the sweep"}}}).dump());
    ReportArgs a;
    a.run_dir = dir.path().string();
    const json r = RunReport(a);
    const std::string page = ReadAll(r["report"].get<std::string>());
    const std::size_t at = page.find("<h2>Run time against error</h2>");
    ASSERT_NE(at, std::string::npos);
    EXPECT_NE(page.find("a note of the sweep"), std::string::npos);
    // One drawable plot: the one whose x values are all <= 0 on a log axis is left out.
    EXPECT_EQ(page.find("nothing to draw"), std::string::npos);
    const std::size_t s0 = page.find("<svg", at), s1 = page.find("</svg>", s0);
    ASSERT_NE(s0, std::string::npos);
    const std::string svg = page.substr(s0, s1 - s0);
    EXPECT_EQ(page.find("<svg", s1), std::string::npos);
    // vantage's three points are circles, the peer's one a square.
    const std::vector<double> cx = Attr(svg, "circle", "cx"), cy = Attr(svg, "circle", "cy");
    ASSERT_EQ(cx.size(), 3u);
    EXPECT_EQ(Attr(svg, "rect", "width").size(), 2u);  // the frame and the peer's square
    // Equal steps of a decade are equal distances, and the middle decade is the middle.
    EXPECT_NEAR(cx[1] - cx[0], cx[2] - cx[1], 0.15);
    EXPECT_GT(cx[1], cx[0]);
    // Linear y: 5 is half-way between 0 and 10, and larger values are higher up.
    EXPECT_NEAR(cy[1] - cy[0], cy[2] - cy[1], 0.15);
    EXPECT_LT(cy[2], cy[0]);
    // The peer's square is centred on vantage's point at the same (x, y).
    const std::vector<double> rx = Attr(svg, "rect", "x"), ry = Attr(svg, "rect", "y");
    ASSERT_EQ(rx.size(), 2u);
    EXPECT_NEAR(rx[1] + 4, cx[1], 0.15);
    EXPECT_NEAR(ry[1] + 4, cy[1], 0.15);
    EXPECT_NE(svg.find("stroke-dasharray"), std::string::npos);  // the peer's legend line
    EXPECT_NE(svg.find("their fill (peer)"), std::string::npos);
    // Every point in the table under the plot.
    const std::string table = page.substr(s1, page.find("</table>", s1) - s1);
    std::size_t rows = 0;
    for (std::size_t p = table.find("<tr><td>"); p != std::string::npos;
         p = table.find("<tr><td>", p + 1))
        ++rows;
    EXPECT_EQ(rows, 4u);
    EXPECT_NE(table.find("<td>their fill</td><td>p0</td><td>10</td><td>5</td>"), std::string::npos)
        << table;
}

}  // namespace
}  // namespace vantage::apps
