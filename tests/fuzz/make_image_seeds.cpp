// make_image_seeds OUT_DIR depth|color|disparity IMAGE...: writes small crops of dataset images
// in the encodings the readers meet (PNG, PGM/PPM, JPEG, TIFF), as seed corpora for the image
// fuzz targets. Full-size frames decode too slowly to fuzz well; the crops keep each format's
// real header and pixel statistics.
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>

int main(int argc, char** argv) {
    if (argc < 4) {
        std::fprintf(stderr, "usage: make_image_seeds OUT_DIR depth|color|disparity IMAGE...\n");
        return 2;
    }
    const std::filesystem::path out = argv[1];
    const std::string kind = argv[2];
    std::filesystem::create_directories(out);
    int written = 0;
    for (int i = 3; i < argc; ++i) {
        const cv::Mat img = cv::imread(argv[i], cv::IMREAD_UNCHANGED);
        if (img.empty()) {
            std::fprintf(stderr, "cannot read %s\n", argv[i]);
            return 1;
        }
        const std::string stem = out / (std::to_string(i - 3) + "_" + kind);
        for (const int w : {4, 16, 40}) {
            const int h = std::max(1, w * 3 / 4);
            const cv::Mat crop =
                    img(cv::Rect((img.cols - w) / 2, (img.rows - h) / 2, w, h)).clone();
            const std::string base = stem + "_" + std::to_string(w);
            bool ok = cv::imwrite(base + ".png", crop);
            if (kind == "color") {
                ok = ok && cv::imwrite(base + ".jpg", crop, {cv::IMWRITE_JPEG_QUALITY, 80});
                ok = ok && cv::imwrite(base + ".ppm", crop);
            } else {
                ok = ok && cv::imwrite(base + ".pgm", crop);
                if (kind == "depth" && crop.depth() == CV_16U) {
                    cv::Mat metres;
                    crop.convertTo(metres, CV_32F, 1.0 / 1000.0);
                    ok = ok && cv::imwrite(base + ".tiff", metres);
                }
            }
            if (!ok) {
                std::fprintf(stderr, "cannot write %s.*\n", base.c_str());
                return 1;
            }
            written += 1;
        }
    }
    std::printf("%d crops of %d images in %s\n", written, argc - 3, out.c_str());
    return 0;
}
