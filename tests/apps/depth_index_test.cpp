// The readers the commands share: a depth folder's index.txt (ReadDepthIndex: comments, blank
// lines, colour paths with blanks, and a malformed line named by file and line) and the camera
// JSON the commands write (IntrinsicsFromJson).
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "apps/depth_command.h"
#include "apps/intrinsics_json.h"
#include "datasets/error.h"
#include "tests/support/temp_dir.h"

namespace vantage::apps {
namespace {

TEST(DepthIndex, ReadsTheRowsInOrderSkippingCommentsAndBlankLines) {
    vantage::testing::TempDir dir;
    vantage::testing::WriteFile(dir.file("index.txt"),
                                "# vantage depth --protocol single: timestamp colour_file "
                                "depth_file\n"
                                "\n"
                                "1.000000 /data/rgb/1.png depth/1.000000.png\n"
                                "   \t\n"
                                "  # an indented comment\n"
                                "1.033333\t/data/rgb/2.png   depth/1.033333.png  \r\n"
                                "1.066667 /data/my scans/rgb 3.png depth/1.066667.png\n");
    const std::vector<DepthIndexRow> rows = ReadDepthIndex(dir.path().string());
    ASSERT_EQ(rows.size(), 3u);
    EXPECT_EQ(rows[0].t, "1.000000");
    EXPECT_EQ(rows[0].color_file, "/data/rgb/1.png");
    EXPECT_EQ(rows[0].depth_file, "depth/1.000000.png");
    // Tabs, runs of blanks, trailing blanks and a CRLF line end separate fields only.
    EXPECT_EQ(rows[1].t, "1.033333");
    EXPECT_EQ(rows[1].color_file, "/data/rgb/2.png");
    EXPECT_EQ(rows[1].depth_file, "depth/1.033333.png");
    // The colour file is everything between the first and the last word.
    EXPECT_EQ(rows[2].t, "1.066667");
    EXPECT_EQ(rows[2].color_file, "/data/my scans/rgb 3.png");
    EXPECT_EQ(rows[2].depth_file, "depth/1.066667.png");
}

TEST(DepthIndex, AnIndexWithOnlyCommentsHasNoRows) {
    vantage::testing::TempDir dir;
    vantage::testing::WriteFile(dir.file("index.txt"), "# header only\n\n");
    EXPECT_TRUE(ReadDepthIndex(dir.path().string()).empty());
}

TEST(DepthIndex, AMalformedLineIsAnIoErrorNamingFileAndLine) {
    const std::vector<std::string> bad = {"1.0 depth/1.0.png",                  // two fields
                                          "1.0",                                // one field
                                          "1.0     depth/1.0.png   ",           // two, blanks
                                          "t1 /data/rgb/1.png depth/1.png",     // not a number
                                          "1.0x /data/rgb/1.png depth/1.png"};  // trailing junk
    for (const std::string& line : bad) {
        vantage::testing::TempDir dir;
        vantage::testing::WriteFile(
            dir.file("index.txt"), "# header\n1.5 /data/rgb/0.png depth/1.5.png\n\n" + line + "\n");
        try {
            ReadDepthIndex(dir.path().string());
            ADD_FAILURE() << "no error for '" << line << "'";
        } catch (const IoError& e) {
            EXPECT_EQ(e.file(), dir.file("index.txt")) << line;
            EXPECT_EQ(e.line(), 4) << line;
            EXPECT_NE(std::string(e.what()).find(dir.file("index.txt") + ":4: "), std::string::npos)
                << e.what();
        }
    }
}

TEST(DepthIndex, AMissingIndexIsAnIoError) {
    vantage::testing::TempDir dir;
    EXPECT_THROW(ReadDepthIndex(dir.path().string()), IoError);
}

TEST(IntrinsicsJson, ReadsEveryField) {
    const nlohmann::json j = {{"fx", 525.5},  {"fy", 520.25},  {"cx", 319.5},     {"cy", 239.75},
                              {"width", 640}, {"height", 480}, {"ignored", "yes"}};
    const PinholeIntrinsics K = IntrinsicsFromJson(j);
    EXPECT_EQ(K.fx, 525.5f);
    EXPECT_EQ(K.fy, 520.25f);
    EXPECT_EQ(K.cx, 319.5f);
    EXPECT_EQ(K.cy, 239.75f);
    EXPECT_EQ(K.width, 640);
    EXPECT_EQ(K.height, 480);
    // Integers where floats are expected read as numbers too (JSON does not tell them apart).
    nlohmann::json ints = j;
    ints["fx"] = 500;
    EXPECT_EQ(IntrinsicsFromJson(ints).fx, 500.f);
}

TEST(IntrinsicsJson, AMissingFieldThrows) {
    for (const char* field : {"fx", "fy", "cx", "cy", "width", "height"}) {
        nlohmann::json j = {{"fx", 1.0}, {"fy", 1.0},  {"cx", 0.5},
                            {"cy", 0.5}, {"width", 2}, {"height", 2}};
        j.erase(field);
        EXPECT_THROW(IntrinsicsFromJson(j), nlohmann::json::exception) << field;
    }
}

}  // namespace
}  // namespace vantage::apps
