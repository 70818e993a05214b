#include "datasets/resample.h"

#include <cmath>
#include <opencv2/imgproc.hpp>

namespace vantage {

CropResize CropResize::To(int src_w, int src_h, int width, int height) {
    VANTAGE_CHECK_ARG(src_w > 0 && src_h > 0 && width > 0 && height > 0,
                      "crop-resize " << src_w << "x" << src_h << " -> " << width << "x" << height);
    CropResize c;
    c.width = width;
    c.height = height;
    const double aspect = static_cast<double>(width) / height;
    if (static_cast<double>(src_w) / src_h > aspect) {  // too wide: crop the sides
        c.crop_h = src_h;
        c.crop_w = std::max(1, static_cast<int>(std::lround(src_h * aspect)));
    } else {  // too tall: crop top and bottom
        c.crop_w = src_w;
        c.crop_h = std::max(1, static_cast<int>(std::lround(src_w / aspect)));
    }
    c.x0 = (src_w - c.crop_w) / 2;
    c.y0 = (src_h - c.crop_h) / 2;
    return c;
}

PinholeIntrinsics CropResize::Apply(const PinholeIntrinsics& K) const {
    const double sx = static_cast<double>(width) / crop_w,
                 sy = static_cast<double>(height) / crop_h;
    PinholeIntrinsics k;
    k.fx = static_cast<float>(K.fx * sx);
    k.fy = static_cast<float>(K.fy * sy);
    k.cx = static_cast<float>((K.cx - x0 + 0.5) * sx - 0.5);
    k.cy = static_cast<float>((K.cy - y0 + 0.5) * sy - 0.5);
    k.width = width;
    k.height = height;
    return k;
}

ColorImage CropResize::Apply(const ColorImage& image) const {
    VANTAGE_CHECK_ARG(x0 + crop_w <= image.cols && y0 + crop_h <= image.rows,
                      "crop exceeds the " << image.cols << "x" << image.rows << " image");
    const cv::Mat roi = image(cv::Rect(x0, y0, crop_w, crop_h));
    if (crop_w == width && crop_h == height) return roi.clone();
    ColorImage out;
    const bool shrink = width < crop_w && height < crop_h;
    cv::resize(roi, out, cv::Size(width, height), 0, 0, shrink ? cv::INTER_AREA : cv::INTER_LINEAR);
    return out;
}

DepthImage CropResize::Apply(const DepthImage& depth) const {
    VANTAGE_CHECK_ARG(x0 + crop_w <= depth.cols && y0 + crop_h <= depth.rows,
                      "crop exceeds the " << depth.cols << "x" << depth.rows << " depth map");
    DepthImage out(height, width, 0.f);
    const double sx = static_cast<double>(crop_w) / width,
                 sy = static_cast<double>(crop_h) / height;
    for (int v = 0; v < height; ++v) {
        // Output pixel centre v maps to source (v + 0.5) * s - 0.5; nearest source pixel.
        const int y = std::min(crop_h - 1, static_cast<int>(std::floor((v + 0.5) * sy))) + y0;
        for (int u = 0; u < width; ++u) {
            const int x = std::min(crop_w - 1, static_cast<int>(std::floor((u + 0.5) * sx))) + x0;
            out(v, u) = depth(y, x);
        }
    }
    return out;
}

}  // namespace vantage
