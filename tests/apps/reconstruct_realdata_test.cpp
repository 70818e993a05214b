// `vantage reconstruct` on every dataset format in ../shared/datasets (a few frames each).
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>

#include "apps/reconstruct_command.h"
#include "tests/support/shared_datasets.h"
#include "tests/support/temp_dir.h"

namespace vantage::apps {
namespace {

namespace fs = std::filesystem;

struct Case {
    const char* folder;
    int frames;
    int min_triangles;
};

class ReconstructRealData : public ::testing::TestWithParam<Case> {};

TEST_P(ReconstructRealData, FusesAndMeshes) {
    VANTAGE_REQUIRE_SHARED_DATASET(path, GetParam().folder);
    testing::TempDir dir;
    ReconstructArgs args;
    args.dataset = path;
    args.out_dir = dir.file("out");
    args.fusion.voxel_size_m = 0.02;
    args.max_frames = GetParam().frames;
    args.quiet = true;
    const auto j = RunReconstruct(args);
    EXPECT_EQ(j["frames_fused"].get<int>(), GetParam().frames);
    EXPECT_EQ(j["frames_with_color"].get<int>(), GetParam().frames);
    EXPECT_GT(j["mesh"]["triangles"].get<int>(), GetParam().min_triangles);
    EXPECT_TRUE(fs::exists(dir.file("out/mesh.ply")));
    EXPECT_TRUE(fs::exists(dir.file("out/tsdf.vdb")));
}

INSTANTIATE_TEST_SUITE_P(AllFormats,
                         ReconstructRealData,
                         ::testing::Values(Case{"7scenes_redkitchen", 5, 10000},
                                           Case{"sun3d_studyroom", 5, 10000},
                                           Case{"icl_nuim_livingroom1_open3d", 5, 10000},
                                           Case{"replica_office0", 4, 10000},
                                           Case{"middlebury2003_teddy_cones/teddy", 2, 1000}),
                         [](const ::testing::TestParamInfo<Case>& info) {
                             std::string n = info.param.folder;
                             for (char& c : n) {
                                 if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
                             }
                             return n;
                         });

}  // namespace
}  // namespace vantage::apps
