#include "dibr/internal/components.h"

#include <algorithm>
#include <numeric>
#include <opencv2/imgproc.hpp>

namespace vantage::dibr_internal {

void FindComponents(const cv::Mat1b& known, int ring_px, Components* out) {
    cv::Mat1b vars;
    cv::compare(known, 0, vars, cv::CMP_EQ);
    if (ring_px > 0) {
        cv::dilate(
            vars, vars,
            cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * ring_px + 1, 2 * ring_px + 1)));
    }
    cv::Mat stats, centroids;
    const int n = cv::connectedComponentsWithStats(vars, out->labels, stats, centroids, 8, CV_32S);
    const int ncomp = std::max(0, n - 1);
    out->boxes.resize(ncomp);
    out->areas.resize(ncomp);
    for (int c = 0; c < ncomp; ++c) {
        const int* s = stats.ptr<int>(c + 1);
        out->boxes[c] = cv::Rect(s[cv::CC_STAT_LEFT], s[cv::CC_STAT_TOP], s[cv::CC_STAT_WIDTH],
                                 s[cv::CC_STAT_HEIGHT]);
        out->areas[c] = s[cv::CC_STAT_AREA];
    }
    out->order.resize(ncomp);
    std::iota(out->order.begin(), out->order.end(), 0);
    std::stable_sort(out->order.begin(), out->order.end(),
                     [&](int a, int b) { return out->areas[a] > out->areas[b]; });
}

}  // namespace vantage::dibr_internal
