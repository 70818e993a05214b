#include "dibr/internal/components.h"

#include <tbb/parallel_invoke.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <numeric>
#include <opencv2/imgproc.hpp>

namespace vantage::dibr_internal {
namespace {

// Calls emit(x0, x1) for the runs of pixels of a row that are variables (mask byte == 0 when
// `zero_is_var`, else != 0), [x0, x1] inclusive, left to right; returns their number.
template <typename Emit>
int RowRuns(const std::uint8_t* m, int W, bool zero_is_var, Emit&& emit) {
    int n = 0;
    for (int x = NextByte(m, 0, W, zero_is_var); x < W; ++n) {
        const int end = NextByte(m, x, W, !zero_is_var);
        emit(x, end - 1);
        x = NextByte(m, end, W, zero_is_var);
    }
    return n;
}

// Images of at least this many pixels have their rows scanned and labelled in parallel (the
// result does not depend on it).
constexpr std::int64_t kParallelPixels = 1 << 16;

// Root of run r, halving the path on the way.
inline int Find(std::vector<int>& parent, int r) {
    while (parent[r] != r) {
        parent[r] = parent[parent[r]];
        r = parent[r];
    }
    return r;
}

// Joins the sets of runs a and b; the root is the smaller index (the run first in raster
// order), so that a component's root is its first run.
inline void Union(std::vector<int>& parent, int a, int b) {
    a = Find(parent, a);
    b = Find(parent, b);
    if (a == b) return;
    if (a < b) {
        parent[b] = a;
    } else {
        parent[a] = b;
    }
}

}  // namespace

void FindComponents(const cv::Mat1b& known, int ring_px, Components* out) {
    const int W = known.cols, H = known.rows;
    const bool parallel = static_cast<std::int64_t>(H) * W >= kParallelPixels;
    // The mask whose runs are the variables: the unknown pixels of `known` (bytes equal to 0),
    // or with a data ring, the non-zero bytes of the dilated unknown mask.
    cv::Mat1b dilated;
    const cv::Mat1b* mask = &known;
    bool zero_is_var = true;
    if (ring_px > 0) {
        cv::compare(known, 0, dilated, cv::CMP_EQ);
        cv::dilate(
            dilated, dilated,
            cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * ring_px + 1, 2 * ring_px + 1)));
        mask = &dilated;
        zero_is_var = false;
    }

    // The label image is kept between calls: only the previous call's variables are cleared,
    // each row from its first run to its last in one fill (the labels between them are 0).
    if (out->labels.rows == H && out->labels.cols == W &&
        static_cast<int>(out->row_runs.size()) == H + 1) {
        ForRows(0, H, parallel, [&](int y) {
            const int k0 = out->row_runs[y], k1 = out->row_runs[y + 1];
            if (k0 == k1) return;
            int* lab = out->labels[y];
            std::fill(lab + out->runs[k0].x0, lab + out->runs[k1 - 1].x1 + 1, 0);
        });
    } else {
        out->labels.create(H, W);
        out->labels.setTo(0);
    }

    // Runs in raster order, row by row (a large image: counted in parallel, then written at
    // their rows' offsets in parallel).
    std::vector<Run>& runs = out->runs;
    std::vector<int>& row_begin = out->row_runs;
    row_begin.assign(H + 1, 0);
    if (!parallel) {
        runs.clear();
        for (int y = 0; y < H; ++y) {
            RowRuns((*mask)[y], W, zero_is_var, [&](int x0, int x1) {
                runs.push_back(Run{y, x0, x1});
            });
            row_begin[y + 1] = static_cast<int>(runs.size());
        }
    } else {
        ForRows(0, H, parallel, [&](int y) {
            row_begin[y + 1] = RowRuns((*mask)[y], W, zero_is_var, [](int, int) {});
        });
        std::partial_sum(row_begin.begin(), row_begin.end(), row_begin.begin());
        runs.resize(static_cast<std::size_t>(row_begin[H]));
        ForRows(0, H, parallel, [&](int y) {
            Run* r = runs.data() + row_begin[y];
            RowRuns((*mask)[y], W, zero_is_var, [&](int x0, int x1) { *r++ = Run{y, x0, x1}; });
        });
    }
    const int nr = static_cast<int>(runs.size());

    // 8-connectivity: a run touches the runs of the row above that overlap it widened by one
    // column on either side. Each set's root is its first run whatever the order of the unions,
    // so a large image joins the rows of its two halves in parallel (each half's unions touch
    // only its own runs), then the two halves.
    std::vector<int>& parent = out->run_label;
    parent.resize(nr);
    std::iota(parent.begin(), parent.end(), 0);
    const auto join_rows = [&](int y0, int y1) {  // each row of [y0, y1) with the row above
        for (int y = y0; y < y1; ++y) {
            int i = row_begin[y - 1];
            const int i_end = row_begin[y];
            for (int j = row_begin[y]; j < row_begin[y + 1]; ++j) {
                const Run& c = runs[j];
                while (i < i_end && runs[i].x1 < c.x0 - 1) ++i;
                for (int k = i; k < i_end && runs[k].x0 <= c.x1 + 1; ++k) Union(parent, j, k);
            }
        }
    };
    const int mid = H / 2;
    if (parallel && mid >= 2) {
        tbb::parallel_invoke([&] { join_rows(1, mid); }, [&] { join_rows(mid + 1, H); });
        join_rows(mid, mid + 1);
    } else {
        join_rows(1, H);
    }

    // Labels in raster order of each component's first pixel (its root run), then boxes and
    // areas; run_label ends up holding each run's component.
    std::vector<int>& root_label = out->scratch;
    root_label.assign(nr, -1);
    int ncomp = 0;
    for (int r = 0; r < nr; ++r) {
        if (parent[r] == r) root_label[r] = ncomp++;
    }
    std::vector<int> x_lo(ncomp, W), x_hi(ncomp, -1), y_lo(ncomp, H), y_hi(ncomp, -1);
    out->areas.assign(ncomp, 0);
    for (int r = 0; r < nr; ++r) {
        // Roots precede their runs, so a root's entry already holds its label.
        const int c = parent[r] == r ? root_label[r] : root_label[Find(parent, r)];
        root_label[r] = c;
        const Run& q = runs[r];
        out->areas[c] += q.x1 - q.x0 + 1;
        x_lo[c] = std::min(x_lo[c], q.x0);
        x_hi[c] = std::max(x_hi[c], q.x1);
        y_lo[c] = std::min(y_lo[c], q.y);
        y_hi[c] = std::max(y_hi[c], q.y);
    }
    parent.swap(root_label);  // run_label: each run's component
    // Each component's runs, in raster order: a counting sort of the runs by component.
    out->component_runs_begin.assign(ncomp + 1, 0);
    for (int r = 0; r < nr; ++r) ++out->component_runs_begin[parent[r] + 1];
    std::partial_sum(out->component_runs_begin.begin(), out->component_runs_begin.end(),
                     out->component_runs_begin.begin());
    out->component_runs.resize(nr);
    {
        std::vector<int>& fill = out->scratch;
        fill.assign(out->component_runs_begin.begin(), out->component_runs_begin.end() - 1);
        for (int r = 0; r < nr; ++r) out->component_runs[fill[parent[r]]++] = r;
    }
    out->boxes.resize(ncomp);
    for (int c = 0; c < ncomp; ++c) {
        out->boxes[c] = cv::Rect(x_lo[c], y_lo[c], x_hi[c] - x_lo[c] + 1, y_hi[c] - y_lo[c] + 1);
    }

    // The label image: 0 everywhere but at the variables.
    ForRows(0, H, parallel, [&](int y) {
        int* lab = out->labels[y];
        for (int r = row_begin[y]; r < row_begin[y + 1]; ++r) {
            std::fill(lab + runs[r].x0, lab + runs[r].x1 + 1, parent[r] + 1);
        }
    });

    out->order.resize(ncomp);
    std::iota(out->order.begin(), out->order.end(), 0);
    std::stable_sort(out->order.begin(), out->order.end(),
                     [&](int a, int b) { return out->areas[a] > out->areas[b]; });
}

}  // namespace vantage::dibr_internal
