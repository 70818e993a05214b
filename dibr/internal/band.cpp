#include "dibr/internal/band.h"

#include <tbb/blocked_range.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <vector>

namespace vantage::dibr_internal {
namespace {

using Interval = ColumnInterval;

template <typename T>
void Grow(std::vector<T>* v, std::size_t n, T value) {
    v->resize(n, value);
}

// Whether more than one thread may run here (the arena and any global_control limit).
inline bool MoreThanOneThread() {
    return tbb::this_task_arena::max_concurrency() > 1 &&
           tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism) > 1;
}

// Calls f(y, x, i) for every stored pixel of the component inside the image, i its storage index
// (rows in parallel when `parallel`).
template <typename F>
void ForStoredPixels(
    const Band& band, const BandComponent& comp, int W, int H, F&& f, bool parallel = false) {
    ForRows(comp.row_begin, comp.row_end, parallel, [&](int k) {
        const SpanRow& r = band.rows[k];
        if (r.y < 0 || r.y >= H) return;
        for (int p = r.piece_begin; p < r.piece_end; ++p) {
            const RowPiece& pc = band.pieces[p];
            for (int x = std::max(pc.x0, 0); x < std::min(pc.x1, W); ++x) f(r.y, x, pc.base + x);
        }
    });
}

// Whether the set-up of this component runs its row passes in parallel.
inline bool ParallelSetUp(const BandInputs& in, const BandComponent& comp) {
    return comp.stored >= in.parallel_min_pixels && MoreThanOneThread();
}

// The piece of a row holding column x, for non-decreasing x between calls; null if none.
class PieceCursor {
   public:
    PieceCursor(const Band& band, const SpanRow& row)
        : p_(band.pieces.data() + row.piece_begin), end_(band.pieces.data() + row.piece_end) {}
    const RowPiece* At(int x) {
        while (p_ != end_ && p_->x1 <= x) ++p_;
        return p_ != end_ && p_->x0 <= x ? p_ : nullptr;
    }
    // The first column of the piece At last moved to (past the column it was asked for when
    // that had none); INT_MAX after the last piece.
    int NextStart() const { return p_ != end_ ? p_->x0 : std::numeric_limits<int>::max(); }

   private:
    const RowPiece* p_;
    const RowPiece* end_;
};

// One row of blocks of a push: each block of 2x2 pixels of the finer level (values v0, v1 and
// presence k0, k1 of its two rows, fw pixels from the pointers on; the second row only when
// two_rows) gets the mean of its present pixels, summed in the order (0, 0), (1, 0), (0, 1),
// (1, 1), and is present when any of them is. Selects, not branches: the blocks' patterns are
// irregular. A block cut by the level's edge counts its pixels inside once. Returns whether
// every block is present.
template <int C>
bool PushRow(const float* v0,
             const float* v1,
             const std::uint8_t* k0,
             const std::uint8_t* k1,
             bool two_rows,
             int fw,
             int gw,
             float* out,
             std::uint8_t* out_w) {
    int missing = 0;
    const auto block = [&](int x, bool has_b) {
        const int xa = 2 * x, xb = has_b ? xa + 1 : xa;
        const bool a = k0[xa] != 0, b = has_b && k0[xb] != 0;
        const bool c = two_rows && k1[xa] != 0, d = two_rows && has_b && k1[xb] != 0;
        const int cnt = int(a) + int(b) + int(c) + int(d);
        out_w[x] = cnt > 0;
        missing += cnt == 0;
        const float n = static_cast<float>(std::max(cnt, 1));
        for (int ch = 0; ch < C; ++ch) {
            float sum = 0.f;
            sum += a ? v0[xa * C + ch] : 0.f;
            sum += b ? v0[xb * C + ch] : 0.f;
            sum += c ? v1[xa * C + ch] : 0.f;
            sum += d ? v1[xb * C + ch] : 0.f;
            out[x * C + ch] = sum / n;
        }
    };
    const int full = fw / 2;
    for (int x = 0; x < full; ++x) block(x, true);
    for (int x = full; x < gw; ++x) block(x, false);
    return missing == 0;
}

// The bilinear pull of a coarser level (w x h values from v) at row y of the level below it
// (pixel-centre aligned: coarse pixel j is centred on fine pixels 2j and 2j + 1).
template <int C>
struct PullRow {
    int w;
    const float* top;  // the coarse rows above and below fine row y
    const float* bottom;
    float ty;
    PullRow(const float* values, int width, int height, int y) : w(width) {
        const float cy = 0.5f * static_cast<float>(y) - 0.25f;
        const int y0 = static_cast<int>(std::floor(cy));
        ty = cy - static_cast<float>(y0);
        top = values + static_cast<std::size_t>(std::clamp(y0, 0, height - 1)) * width * C;
        bottom = values + static_cast<std::size_t>(std::clamp(y0 + 1, 0, height - 1)) * width * C;
    }
    float At(int x, int c) const {
        const float cx = 0.5f * static_cast<float>(x) - 0.25f;
        const int x0 = static_cast<int>(std::floor(cx));
        const float tx = cx - static_cast<float>(x0);
        const int xa = std::clamp(x0, 0, w - 1), xb = std::clamp(x0 + 1, 0, w - 1);
        const float top_v = (1 - tx) * top[xa * C + c] + tx * top[xb * C + c];
        const float bot_v = (1 - tx) * bottom[xa * C + c] + tx * bottom[xb * C + c];
        return (1 - ty) * top_v + ty * bot_v;
    }
};

// Push-pull interpolation (Gortler et al. 1996) over the bounding box of the component's rows:
// 2x2 means of the known pixels up to the first level without a gap, then every gap takes the
// bilinear interpolation of the coarser level (pixel-centre aligned). Writes the unknown
// variables of the component into band->tmp (interleaved), clamped to the box.
//
// The finest level is the image itself: level 1 is pushed straight from the image and the
// known mask, and the pull to the finest level is evaluated at the component's variables only
// (its runs, band->runs), so the set-up costs one pass over the box, not a copy of it and a
// pass over every pixel of it.
template <int C>
void PushPull(const BandInputs& in, const BandComponent& comp, Band* band) {
    const int W = in.image->cols, H = in.image->rows;
    int bx0 = W, bx1 = 0, by0 = H, by1 = 0;
    for (int k = comp.row_begin; k < comp.row_end; ++k) {
        const SpanRow& r = band->rows[k];
        if (r.y < 0 || r.y >= H || r.piece_begin == r.piece_end) continue;
        bx0 = std::min(bx0, std::max(band->pieces[r.piece_begin].x0, 0));
        bx1 = std::max(bx1, std::min(band->pieces[r.piece_end - 1].x1, W));
        by0 = std::min(by0, r.y);
        by1 = std::max(by1, r.y + 1);
    }
    struct Level {
        int w, h;
        std::size_t off;  // into the stored pyramid (levels 1 and up)
    };
    Level levels[32];
    int nlev = 1;
    levels[0] = {bx1 - bx0, by1 - by0, 0};
    std::size_t total = 0;
    while ((levels[nlev - 1].w > 1 || levels[nlev - 1].h > 1) && nlev < 32) {
        const Level& l = levels[nlev - 1];
        levels[nlev] = {(l.w + 1) / 2, (l.h + 1) / 2, total};
        total += static_cast<std::size_t>(levels[nlev].w) * levels[nlev].h;
        ++nlev;
    }
    band->pyr.resize(total * C);
    band->pyr_w.resize(total);
    float* const v = band->pyr.data();
    std::uint8_t* const w = band->pyr_w.data();
    const bool parallel = ParallelSetUp(in, comp);
    // The component has unknown pixels, so the finest level is never complete.
    bool complete = nlev == 1;
    int top = 0;
    if (nlev > 1) {
        // Level 1 from the image and the known mask.
        const Level& f = levels[0];
        const Level& g = levels[1];
        std::atomic<bool> all_known{true};
        ForRows(0, g.h, parallel, [&](int y) {
            const int fy0 = by0 + 2 * y, fy1 = std::min(fy0 + 1, by1 - 1);
            const std::size_t j = static_cast<std::size_t>(y) * g.w;
            if (!PushRow<C>(in.image->ptr<float>(fy0) + bx0 * C,
                            in.image->ptr<float>(fy1) + bx0 * C, (*in.known)[fy0] + bx0,
                            (*in.known)[fy1] + bx0, fy1 > fy0, f.w, g.w, v + j * C, w + j)) {
                all_known.store(false, std::memory_order_relaxed);
            }
        });
        complete = all_known.load();
        top = 1;
    }
    while (!complete && top + 1 < nlev) {
        const Level& f = levels[top];
        const Level& g = levels[top + 1];
        complete = true;
        for (int y = 0; y < g.h; ++y) {
            const int fy0 = 2 * y, fy1 = std::min(fy0 + 1, f.h - 1);
            const std::size_t r0 = f.off + static_cast<std::size_t>(fy0) * f.w;
            const std::size_t r1 = f.off + static_cast<std::size_t>(fy1) * f.w;
            const std::size_t j = g.off + static_cast<std::size_t>(y) * g.w;
            complete &= PushRow<C>(v + r0 * C, v + r1 * C, w + r0, w + r1, fy1 > fy0, f.w, g.w,
                                   v + j * C, w + j);
        }
        ++top;
    }
    for (int l = top; l-- > 1;) {
        const Level& f = levels[l];
        const Level& g = levels[l + 1];
        for (int y = 0; y < f.h; ++y) {
            const PullRow<C> pull(v + g.off * C, g.w, g.h, y);
            const std::size_t row = f.off + static_cast<std::size_t>(y) * f.w;
            for (int x = 0; x < f.w; ++x) {
                if (w[row + x]) continue;
                for (int c = 0; c < C; ++c) v[(row + x) * C + c] = pull.At(x, c);
            }
        }
    }
    // The pull to the variables, along the component's runs (each inside one piece of its row).
    // (A one-pixel box, nlev = 1, has no variable with a known neighbour: never here.)
    if (nlev == 1) return;
    const int vy0 = band->rows[comp.row_begin].y + 1;
    ForRows(comp.row_begin + 1, comp.row_end - 1, parallel, [&](int k) {
        const SpanRow& r = band->rows[k];
        const int y = r.y;
        const std::uint8_t* kn = (*in.known)[y];
        float* const tmp = band->tmp.data();
        const PullRow<C> pull(v, levels[1].w, levels[1].h, y - by0);
        PieceCursor cursor(*band, r);
        for (int j = band->run_rows[y - vy0]; j < band->run_rows[y - vy0 + 1]; ++j) {
            const Interval& q = band->runs[j];
            const int base = cursor.At(q.lo)->base;
            for (int x = q.lo; x <= q.hi; ++x) {
                if (kn[x]) continue;  // a known variable (data term) keeps its value
                const std::size_t i = static_cast<std::size_t>(base + x) * C;
                for (int c = 0; c < C; ++c) {
                    tmp[i + c] = std::clamp(pull.At(x - bx0, c), comp.lo[c], comp.hi[c]);
                }
            }
        }
    });
}

// Cold start: the middle of the box.
void MidFill(const BandInputs& in, const BandComponent& comp, Band* band) {
    const int C = in.channels;
    ForStoredPixels(*band, comp, in.image->cols, in.image->rows, [&](int y, int x, int i) {
        if (!band->var[i] || (*in.known)(y, x)) return;
        for (int c = 0; c < C; ++c) {
            band->tmp[static_cast<std::size_t>(i) * C + c] = 0.5f * (comp.lo[c] + comp.hi[c]);
        }
    });
}

// Warm start from a given image (the coarse level of a pyramid solve), clamped to the box.
void InitialFill(const BandInputs& in, const BandComponent& comp, Band* band) {
    const int C = in.channels;
    ForStoredPixels(*band, comp, in.image->cols, in.image->rows, [&](int y, int x, int i) {
        if (!band->var[i] || (*in.known)(y, x)) return;
        const float* init = in.initial->ptr<float>(y);
        for (int c = 0; c < C; ++c) {
            const float g = init[x * C + c];
            if (!std::isfinite(g)) continue;  // initial_partial: keeps the fill under it
            band->tmp[static_cast<std::size_t>(i) * C + c] = std::clamp(g, comp.lo[c], comp.hi[c]);
        }
    });
}

// One image row's inputs to SetValues.
struct PixelRow {
    const std::uint8_t* known;
    const float* image;
    const int* labels;
    const int* labels_below;  // (any row when there is none below: masked by has_below)
    const float* weights;     // null: g = 1; interleaved (g_x, g_y) when directional
    bool has_below, data_term, directional;
    int label, width, edge_y;
};

// Values, variables, data weights, edge bits and radii of columns [x0, x1) of a row, stored
// from base + x0 on. Selects, not branches (known and unknown pixels alternate irregularly):
// every store is unconditional, of the value or of the 0 the storage already holds. The last
// column of the image is taken apart (no pixel right of it to read).
template <int C>
void SetValues(const PixelRow& r,
               int base,
               int x0,
               int x1,
               float* tmp,
               float* fv,
               float* lambda,
               float* radius,
               float* wx,
               float* wy,
               float* ix,
               float* iy,
               std::uint8_t* var,
               std::uint8_t* edge) {
    const auto one = [&](int x, bool right_exists) {
        const std::size_t i = static_cast<std::size_t>(base + x);
        const bool k = r.known[x] != 0;
        for (int c = 0; c < C; ++c) {
            const float v = k ? r.image[x * C + c] : 0.f;
            tmp[i * C + c] = v;
            fv[i * C + c] = v;
        }
        const bool v = r.labels[x] == r.label;
        var[i] = v;
        lambda[i] = v && k && r.data_term ? 1.f : 0.f;
        edge[i] = static_cast<std::uint8_t>((right_exists ? 1 : 0) | r.edge_y);
        const bool right = right_exists && r.labels[x + 1] == r.label;
        const bool below = r.has_below && r.labels_below[x] == r.label;
        const bool active = v || right || below;
        if (r.directional) {
            // (weights are present: directional needs them)
            const float gx = r.weights[2 * x], gy = r.weights[2 * x + 1];
            const float g = std::max(gx, gy);
            radius[i] = active ? g : 0.f;
            wx[i] = active ? gx : 0.f;
            wy[i] = active ? gy : 0.f;
            ix[i] = active && gx > 0.f ? 1.f / (gx * gx) : 0.f;
            iy[i] = active && gy > 0.f ? 1.f / (gy * gy) : 0.f;
        } else {
            const float g = r.weights != nullptr ? r.weights[x] : 1.f;
            radius[i] = active ? g : 0.f;
        }
    };
    const int inner = std::min(x1, r.width - 1);
    for (int x = x0; x < inner; ++x) one(x, true);
    for (int x = std::max(inner, x0); x < x1; ++x) one(x, false);
}

// The runs of image row y among a component's (rows vy0 to vy1, run_rows[y - vy0] the first
// run of row y): [*first, *end), empty outside those rows.
inline void RunsOfRow(const std::vector<int>& run_rows, int vy0, int vy1, int y, int* first,
                      int* end) {
    const bool in_rows = y >= vy0 && y <= vy1;
    *first = in_rows ? run_rows[y - vy0] : 0;
    *end = in_rows ? run_rows[y - vy0 + 1] : 0;
}

// The box of the known values among the 8 neighbours of the runs of variables (rows vy0 to
// vy1, run_rows[y - vy0] the first run of row y): the rows above, at and below each run, one
// column wider on either side, and with a data term the known variables themselves. The
// component is 8-connected, so the unknown pixels there are its own runs: in the rows above
// and below only the gaps between their runs are read, and in the run's own row only its two
// ends, or the whole run with a data term (a blob costs its outline, not its area). C is known
// at compile time so that the running minima and maxima stay in registers.
template <int C>
void KnownBox(const BandInputs& in,
              const std::vector<Interval>& runs,
              const std::vector<int>& run_rows,
              int vy0,
              int vy1,
              float* lo_out,
              float* hi_out) {
    const cv::Mat& image = *in.image;
    const cv::Mat1b& known = *in.known;
    const int W = image.cols, H = image.rows;
    constexpr float kInf = std::numeric_limits<float>::infinity();
    float lo[C], hi[C];
    for (int c = 0; c < C; ++c) {
        lo[c] = kInf;
        hi[c] = -kInf;
    }
    // Known pixels of [x0, x1] in row yy into the box (the mask is still asked: a select).
    const auto scan = [&](int yy, int x0, int x1) {
        const std::uint8_t* kn = known[yy];
        const float* img = image.ptr<float>(yy);
        for (int xx = x0; xx <= x1; ++xx) {
            const bool k = kn[xx] != 0;
            for (int c = 0; c < C; ++c) {
                const float v = img[xx * C + c];
                lo[c] = std::min(lo[c], k ? v : kInf);
                hi[c] = std::max(hi[c], k ? v : -kInf);
            }
        }
    };
    for (int y = vy0; y <= vy1; ++y) {
        // Per neighbour row: the first of its runs that may reach the current span (the spans
        // of row y move right, so it only moves forward).
        int first[2], end[2];
        RunsOfRow(run_rows, vy0, vy1, y - 1, &first[0], &end[0]);
        RunsOfRow(run_rows, vy0, vy1, y + 1, &first[1], &end[1]);
        for (int j = run_rows[y - vy0]; j < run_rows[y - vy0 + 1]; ++j) {
            const int x0 = std::max(runs[j].lo - 1, 0), x1 = std::min(runs[j].hi + 1, W - 1);
            if (in.data_term) {  // known variables see their own values
                scan(y, x0, x1);
            } else {
                scan(y, x0, x0);
                scan(y, x1, x1);
            }
            for (int side = 0; side < 2; ++side) {
                const int yy = y - 1 + 2 * side;
                if (yy < 0 || yy >= H) continue;
                while (first[side] < end[side] && runs[first[side]].hi < x0) ++first[side];
                int t = first[side];
                for (int x = x0; x <= x1;) {
                    if (t < end[side] && runs[t].lo <= x) {  // x lies in a run: skip it
                        x = runs[t].hi + 1;
                        ++t;
                        continue;
                    }
                    const int gap_end = t < end[side] ? std::min(runs[t].lo - 1, x1) : x1;
                    scan(yy, x, gap_end);
                    x = gap_end + 1;
                }
            }
        }
    }
    for (int c = 0; c < C; ++c) {
        lo_out[c] = lo[c];
        hi_out[c] = hi[c];
    }
}

}  // namespace

void Band::Clear() {
    size = 0;
    components.clear();
    rows.clear();
    pieces.clear();
    dual.clear();
    primal.clear();
    tmp.clear();
    f.clear();
    radius.clear();
    wx.clear();
    wy.clear();
    ix.clear();
    iy.clear();
    sx.clear();
    sy.clear();
    shrink.clear();
    tau.clear();
    lambda.clear();
    var.clear();
    edge.clear();
    node.clear();
}

std::int64_t Band::num_variables() const {
    std::int64_t n = 0;
    for (const BandComponent& c : components) n += c.num_variables;
    return n;
}

bool AppendComponent(const BandInputs& in,
                     int label,
                     const cv::Rect& bbox,
                     bool push_pull,
                     Band* band,
                     float* constant) {
    const cv::Mat& image = *in.image;
    const cv::Mat1i& labels = in.components->labels;
    const cv::Mat1b& known = *in.known;
    const bool has_w = in.weights && !in.weights->empty();
    const bool directional = has_w && in.weights->channels() == 2;
    const int W = image.cols, H = image.rows, C = in.channels;
    const int vy0 = bbox.y, vy1 = bbox.y + bbox.height - 1;
    band->channels = C;
    band->preconditioned = in.preconditioned;
    band->directional = directional;

    // Box of the known values among the 8 neighbours of the variables (and of the known
    // variables themselves, with a data term); a constant box needs no band at all. The runs
    // of variables of each row are collected on the way.
    BandComponent comp;
    comp.label = label;
    // The component's runs (in raster order) by row of its box.
    const Components& comps = *in.components;
    const int ci = label - 1;
    std::vector<Interval>& runs = band->runs;
    std::vector<int>& run_rows = band->run_rows;
    runs.clear();
    run_rows.assign(bbox.height + 1, 0);
    int row = 0;  // rows of the box before `row` have their first run set
    for (int k = comps.component_runs_begin[ci]; k < comps.component_runs_begin[ci + 1]; ++k) {
        const Run& q = comps.runs[comps.component_runs[k]];
        for (; row <= q.y - vy0; ++row) run_rows[row] = static_cast<int>(runs.size());
        runs.push_back(Interval{q.x0, q.x1});
        comp.num_variables += q.x1 - q.x0 + 1;
    }
    for (; row <= bbox.height; ++row) run_rows[row] = static_cast<int>(runs.size());
    float lo[kMaxChannels], hi[kMaxChannels];
    WithChannels(
        C, [&](auto c) { KnownBox<decltype(c)::value>(in, runs, run_rows, vy0, vy1, lo, hi); });
    bool is_constant = true;
    for (int c = 0; c < C; ++c) {
        comp.lo[c] = lo[c];
        comp.hi[c] = hi[c];
        if (!(comp.lo[c] <= comp.hi[c])) comp.lo[c] = comp.hi[c] = 0.f;  // no known neighbour
        is_constant = is_constant && comp.lo[c] == comp.hi[c];
        constant[c] = comp.lo[c];
    }
    if (is_constant) return false;

    // The pixels row y stores: its nodes and the pixel right of each (the x difference reads
    // u(x + 1)), its variables and the pixel left of each (the divergence reads p(x - 1)), the
    // nodes of the row above (their y difference reads u(y, x)) and the variables of the row
    // below (their divergence reads p(y, x)). Node (y, x) touches the variables (y, x), (y, x + 1)
    // and (y + 1, x). In runs of variables: row y's runs widened to [lo - 1, hi + 1], row
    // y + 1's to [lo, hi + 1] (to [lo, hi] for the padding row above the image, which has no
    // node), row y - 1's to [max(lo - 1, 0), hi]; each list is sorted by column, so a merge of
    // the three takes the intervals in column order. Stored pixels at most kMergeGap apart make
    // one piece, as the kernels' spans do, so that a span never leaves its piece (padding:
    // columns -1 and width may be stored).
    const int nrows = bbox.height + 2;
    comp.row_begin = static_cast<int>(band->rows.size());
    comp.row_end = comp.row_begin + nrows;
    const int first = band->size;
    int size = band->size;
    for (int k = 0; k < nrows; ++k) {
        const int y = vy0 - 1 + k;
        int a0, a1, m0, m1, b0, b1;  // runs of rows y - 1, y and y + 1
        RunsOfRow(run_rows, vy0, vy1, y - 1, &a0, &a1);
        RunsOfRow(run_rows, vy0, vy1, y, &m0, &m1);
        RunsOfRow(run_rows, vy0, vy1, y + 1, &b0, &b1);
        const int below_hi = y >= 0 ? 1 : 0;
        SpanRow r;
        r.y = y;
        r.piece_begin = static_cast<int>(band->pieces.size());
        // kSlack slots of slack after each piece: a span rounded up over them reads u at i + 1
        // here and, as this piece holds the nodes above the next row's variables and the pixels
        // below the previous row's nodes, u at i + down and p at i + up inside the neighbouring
        // rows' slack. Slack stays zero: no radius, no tau.
        const auto emit = [&](int lo, int hi) {
            band->pieces.push_back(RowPiece{lo, hi + 1, size - lo});
            size += hi + 1 - lo + kSlack;
        };
        int open_lo = 0, open_hi = 0;
        bool open = false;
        for (;;) {
            // The next interval in column order: the smallest left end of the lists' heads.
            int lo = std::numeric_limits<int>::max(), hi = 0;
            int* head = nullptr;
            if (a0 < a1 && std::max(runs[a0].lo - 1, 0) < lo) {
                lo = std::max(runs[a0].lo - 1, 0);
                hi = runs[a0].hi;
                head = &a0;
            }
            if (m0 < m1 && runs[m0].lo - 1 < lo) {
                lo = runs[m0].lo - 1;
                hi = runs[m0].hi + 1;
                head = &m0;
            }
            if (b0 < b1 && runs[b0].lo < lo) {
                lo = runs[b0].lo;
                hi = runs[b0].hi + below_hi;
                head = &b0;
            }
            if (head == nullptr) break;
            ++*head;
            if (open && lo <= open_hi + kMergeGap + 1) {
                open_hi = std::max(open_hi, hi);
                continue;
            }
            if (open) emit(open_lo, open_hi);
            open = true;
            open_lo = lo;
            open_hi = hi;
        }
        if (open) emit(open_lo, open_hi);
        r.piece_end = static_cast<int>(band->pieces.size());
        band->rows.push_back(r);
    }
    band->size = size;
    comp.storage_begin = first;
    comp.stored = size - first;
    const std::size_t n = static_cast<std::size_t>(size);
    Grow(&band->tmp, n * C, 0.f);
    Grow(&band->f, n * C, 0.f);
    for (auto* v :
         {&band->radius, &band->sx, &band->sy, &band->shrink, &band->tau, &band->lambda}) {
        Grow(v, n, 0.f);
    }
    if (directional) {
        for (auto* v : {&band->wx, &band->wy, &band->ix, &band->iy}) Grow(v, n, 0.f);
    }
    Grow(&band->var, n, std::uint8_t{0});
    Grow(&band->edge, n, std::uint8_t{0});

    // Values, variables, edges, radii.
    const bool parallel = ParallelSetUp(in, comp);
    ForRows(comp.row_begin, comp.row_end, parallel, [&](int k) {
        const SpanRow& r = band->rows[k];
        const int y = r.y;
        if (y < 0 || y >= H) return;
        // The arrays through local pointers: the byte arrays would otherwise make every store
        // reload them from the band.
        float* const tmp = band->tmp.data();
        float* const fv = band->f.data();
        float* const lambda = band->lambda.data();
        float* const radius = band->radius.data();
        float* const wx = directional ? band->wx.data() : nullptr;
        float* const wy = directional ? band->wy.data() : nullptr;
        float* const ix = directional ? band->ix.data() : nullptr;
        float* const iy = directional ? band->iy.data() : nullptr;
        std::uint8_t* const var = band->var.data();
        std::uint8_t* const edge = band->edge.data();
        const std::uint8_t* const kn = known[y];
        const float* const img = image.ptr<float>(y);
        const int* const lab = labels[y];
        const int* const lab_below = y + 1 < H ? labels[y + 1] : nullptr;
        const float* const wr = has_w ? in.weights->ptr<float>(y) : nullptr;
        const int edge_y = y + 1 < H ? 2 : 0;
        PixelRow row{kn,           img,
                     lab,          lab_below != nullptr ? lab_below : lab,
                     wr,           lab_below != nullptr,
                     in.data_term, directional,
                     label,        W,
                     edge_y};
        for (int p = r.piece_begin; p < r.piece_end; ++p) {
            const RowPiece& pc = band->pieces[p];
            const int x0 = std::max(pc.x0, 0), x1 = std::min(pc.x1, W);
            WithChannels(C, [&](auto c) {
                SetValues<decltype(c)::value>(row, pc.base, x0, x1, tmp, fv, lambda, radius, wx, wy,
                                              ix, iy, var, edge);
            });
        }
    });

    // Unit steps: sx, sy hold g / n_var (preconditioned) or 1, shrink the factor k of
    // shrink = 1 / (1 + k alpha / s), tau 1 / sum of g (preconditioned) or 1. The pixel below
    // an active node and the node above a variable are stored (see the pieces above).
    // Each piece in sub-ranges whose neighbours in the row below (above) lie in one piece of it
    // or in none, so that the loops over them are free of branches (selects; the terms of
    // absent neighbours are exact zeros added, so the sums are the branching ones bit for bit).
    const bool pre = in.preconditioned;
    ForRows(comp.row_begin, comp.row_end - 1, parallel, [&](int k) {
        // The arrays through local pointers: the byte arrays would otherwise make every store
        // reload them from the band.
        const float* const radius = band->radius.data();
        const float* const wx = band->wx.data();
        const float* const wy = band->wy.data();
        const std::uint8_t* const edge = band->edge.data();
        const std::uint8_t* const var = band->var.data();
        float* const sx = band->sx.data();
        float* const sy = band->sy.data();
        float* const shrink = band->shrink.data();
        float* const tau = band->tau.data();
        const SpanRow& r = band->rows[k];
        const int y = r.y;
        if (y < 0 || y >= H) return;  // padding outside the image: no node, no variable
        // Calls f(x0, x1, q) on the sub-ranges of piece pc (inside the image) with one
        // neighbour piece q in `other` (null: none).
        const auto sub_ranges = [&](const RowPiece& pc, PieceCursor& other, auto&& f) {
            for (int x = std::max(pc.x0, 0), xe = std::min(pc.x1, W); x < xe;) {
                const RowPiece* q = other.At(x);
                const int end = std::min(xe, q ? q->x1 : other.NextStart());
                f(x, end, q);
                x = end;
            }
        };
        PieceCursor below(*band, band->rows[k + 1]);
        for (int p = r.piece_begin; p < r.piece_end; ++p) {
            const RowPiece& pc = band->pieces[p];
            sub_ranges(pc, below, [&](int x0, int x1, const RowPiece* q) {
                // The pixel below, where there is one (else any stored pixel: masked).
                const int down = q ? q->base - pc.base : 0;
                const bool has_below = q != nullptr;
                if (directional) {
                    // sigma_q = 1 / max(g_x n_x, g_y n_y) (preconditioned) or 1 / g^2, one per
                    // node; the steps of p are g_x^2 sigma_q and g_y^2 sigma_q, the shrink's
                    // factor g sigma_q (see Finalize).
                    for (int x = x0; x < x1; ++x) {
                        const int i = pc.base + x;
                        const float g = radius[i], gx = wx[i], gy = wy[i];
                        const bool ex = (edge[i] & 1) != 0, ey = (edge[i] & 2) != 0;
                        const int vx = ex ? int(var[i]) + int(var[i + 1]) : 0;
                        const int vy = ey && has_below ? int(var[i]) + int(var[i + down]) : 0;
                        const float d =
                            std::max(gx * static_cast<float>(vx), gy * static_cast<float>(vy));
                        const float den = pre ? (d > 0.f ? d : g) : g * g;
                        const bool node = g > 0.f;
                        const float sq = node ? 1.f / den : 0.f;
                        sx[i] = node && ex ? gx * gx * sq : 0.f;
                        sy[i] = node && ey ? gy * gy * sq : 0.f;
                        shrink[i] = node ? g * sq : 0.f;
                    }
                    return;
                }
                for (int x = x0; x < x1; ++x) {
                    const int i = pc.base + x;
                    const float g = radius[i];
                    const bool ex = (edge[i] & 1) != 0, ey = (edge[i] & 2) != 0;
                    const int vx = ex ? int(var[i]) + int(var[i + 1]) : 0;
                    const int vy = ey && has_below ? int(var[i]) + int(var[i + down]) : 0;
                    const int nv = std::max(std::max(vx, vy), 1);
                    const float s = pre ? g / static_cast<float>(nv) : 1.f;
                    const bool node = g > 0.f;
                    sx[i] = node && ex ? s : 0.f;
                    sy[i] = node && ey ? s : 0.f;
                    const float sh = pre ? 1.f / static_cast<float>(nv) : 1.f / g;
                    shrink[i] = node ? sh : 0.f;
                }
            });
        }
        if (k == comp.row_begin) return;  // the padding row above has no variable
        PieceCursor above(*band, band->rows[k - 1]);
        for (int p = r.piece_begin; p < r.piece_end; ++p) {
            const RowPiece& pc = band->pieces[p];
            sub_ranges(pc, above, [&](int x0, int x1, const RowPiece* q) {
                const int up = q ? q->base - pc.base : 0;
                const bool has_above = q != nullptr && y > 0;
                // The weights of the x and y differences (radius, or wx and wy).
                const float* const gx = directional ? band->wx.data() : radius;
                const float* const gy = directional ? band->wy.data() : radius;
                const auto one = [&](int x, float left) {
                    const int i = pc.base + x;
                    const std::uint8_t e = edge[i];
                    float colsum = 0.f;
                    colsum += (e & 1) ? gx[i] : 0.f;
                    colsum += (e & 2) ? gy[i] : 0.f;
                    colsum += left;
                    colsum += has_above ? gy[i + up] : 0.f;
                    const float t = pre ? (colsum > 0.f ? 1.f / colsum : 0.f) : 1.f;
                    tau[i] = var[i] ? t : 0.f;
                };
                // The first column may be the storage's first pixel: its left neighbour is
                // read only when it exists. Past it, the pixel left is stored (or slack).
                if (x0 < x1) one(x0, x0 > 0 ? gx[pc.base + x0 - 1] : 0.f);
                for (int x = x0 + 1; x < x1; ++x) one(x, gx[pc.base + x - 1]);
            });
        }
    });
    if (!in.initial || in.initial_partial) {
        if (push_pull) {
            WithChannels(C, [&](auto c) { PushPull<decltype(c)::value>(in, comp, band); });
        } else {
            MidFill(in, comp, band);
        }
    }
    if (in.initial) InitialFill(in, comp, band);
    band->components.push_back(comp);
    return true;
}

void SetDataProx(Band* band, std::size_t i0, std::size_t i1) {
    const std::size_t n = static_cast<std::size_t>(band->size);
    const float* const tau = band->tau.data();
    const float* const lam = band->lambda.data();
    float* const c1 = band->c1.data();
    for (std::size_t i = i0; i < i1; ++i) c1[i] = 1.f / (1.f + tau[i] * lam[i]);
    for (int c = 0; c < band->channels; ++c) {
        float* const c2 = band->c2.data() + c * n;
        const float* const f = band->f.data() + c * n;
        for (std::size_t i = i0; i < i1; ++i) c2[i] = tau[i] * lam[i] * f[i] * c1[i];
    }
}

void Finalize(float step_scale,
              float scale_factor,
              float tau0,
              float sigma0,
              float huber_alpha,
              float lambda,
              Band* band,
              std::int64_t parallel_min_pixels) {
    const std::size_t n = static_cast<std::size_t>(band->size);
    const int C = band->channels;
    const bool parallel = band->size >= parallel_min_pixels && MoreThanOneThread();
    // Calls f(i0, i1) on consecutive ranges of storage [b, e): in parallel when `parallel`.
    const auto for_range = [&](std::size_t b, std::size_t e, auto&& f) {
        if (!parallel) return f(b, e);
        tbb::parallel_for(tbb::blocked_range<std::size_t>(b, e, 4096),
                          [&](const tbb::blocked_range<std::size_t>& r) { f(r.begin(), r.end()); });
    };
    // Planar channels.
    for (auto* v : {&band->u, &band->ubar, &band->px, &band->py}) v->assign(n * C, 0.f);
    std::vector<float> f(n * C);
    // (Through local pointers, so that the loops vectorize: a store through the band's vectors
    // would reload their pointers. With the node bytes below, callgrind over a 7-Scenes frame's
    // restore: Finalize 3.56 M -> 2.12 M instructions; built-in 640x480 on 2 threads within
    // the noise, 12.47 -> 12.36 ms and 11.92 -> 11.90 ms, medians of five alternated rounds.)
    for_range(0, n, [&](std::size_t i0, std::size_t i1) {
        const float* __restrict tmp = band->tmp.data();
        const float* __restrict fin = band->f.data();
        float* __restrict u = band->u.data();
        float* __restrict fout = f.data();
        if (C == 1) {
            std::copy(tmp + i0, tmp + i1, u + i0);
            std::copy(fin + i0, fin + i1, fout + i0);
            return;
        }
        for (std::size_t i = i0; i < i1; ++i) {
            for (int c = 0; c < C; ++c) {
                u[c * n + i] = tmp[i * C + c];
                fout[c * n + i] = fin[i * C + c];
            }
        }
    });
    band->f.swap(f);
    const bool data = lambda > 0.f;
    if (data) {
        band->c1.assign(n, 1.f);
        band->c2.assign(n * C, 0.f);
    }
    // The active nodes (g > 0) as bytes, for the spans below.
    band->node.resize(n);
    for_range(0, n, [&](std::size_t i0, std::size_t i1) {
        std::uint8_t* __restrict node = band->node.data();
        const float* __restrict radius = band->radius.data();
        for (std::size_t i = i0; i < i1; ++i) node[i] = radius[i] > 0.f;
    });
    band->dual.clear();
    band->primal.clear();
    band->row_dual.assign(band->rows.size() + 1, 0);
    band->row_primal.assign(band->rows.size() + 1, 0);
    for (std::size_t ci = 0; ci < band->components.size(); ++ci) {
        BandComponent& comp = band->components[ci];
        float range = 0.f;
        for (int c = 0; c < C; ++c) range = std::max(range, comp.hi[c] - comp.lo[c]);
        comp.step_scale = step_scale > 0.f ? step_scale : std::max(scale_factor * range, 1e-30f);
        const float s = comp.step_scale;
        const bool pre = band->preconditioned;
        const float sig = (pre ? 1.f : sigma0) / s;
        const float ts = (pre ? 1.f : tau0) * s;
        const float ka = (pre ? 1.f : sigma0) * huber_alpha / s;
        const auto i0 = static_cast<std::size_t>(comp.storage_begin);
        const auto i1 = static_cast<std::size_t>(comp.storage_begin + comp.stored);
        for_range(i0, i1, [&](std::size_t j0, std::size_t j1) {
            for (std::size_t i = j0; i < j1; ++i) {
                band->sx[i] *= sig;
                band->sy[i] *= sig;
                band->tau[i] *= ts;
                band->shrink[i] = 1.f / (1.f + band->shrink[i] * ka);
                band->lambda[i] *= lambda;
            }
            if (data) SetDataProx(band, j0, j1);
        });
        // The kernels iterate only runs of active nodes and of variables: a piece holds more
        // than its variables (their rings, and gaps up to kMergeGap). Runs at most kMergeGap apart
        // are merged (inactive nodes keep p = 0: zero radius; fixed pixels keep their value:
        // zero tau), and each span is rounded up to whole vectors over the row's inactive
        // nodes, fixed pixels and slack, so no scalar remainder loop runs.
        // Runs of members (non-zero bytes of `mask`, found by NextByte) of piece pc at most
        // kMergeGap apart whose neighbours in the row `next` (below or above) lie in one piece
        // of it, each rounded up to whole vectors but not past cap nor into the next run.
        // emit(i0, i1, offset to the neighbour row).
        const auto runs = [&](const RowPiece& pc, const SpanRow& next, int cap,
                              const std::uint8_t* mask, auto&& emit) {
            PieceCursor other(*band, next);
            int open = -1, last = -1, off = 0;
            const auto close = [&](int limit) {
                const int rounded = open + (last + 1 - open + kLanes - 1) / kLanes * kLanes;
                emit(open, std::min(rounded, limit), off);
            };
            const std::uint8_t* m = mask + pc.base;  // indexed by column
            for (int x = NextByte(m, pc.x0, pc.x1, false); x < pc.x1;) {
                const int end = NextByte(m, x, pc.x1, true);  // members [x, end)
                while (x < end) {
                    const RowPiece* q = other.At(x);
                    const int i = pc.base + x;
                    // Every member's neighbour is stored; a member without one would read
                    // outside the band, so it cannot be: it ends the run and starts none.
                    if (!q) {
                        if (open >= 0) close(std::min(cap, i));
                        open = -1;
                        x = std::min(end, other.NextStart());  // none up to the next piece
                        continue;
                    }
                    const int o = q->base - pc.base;
                    const int sub_end = std::min(end, q->x1);  // same neighbour piece
                    if (open >= 0 && (i - last > kMergeGap + 1 || o != off)) {
                        close(std::min(cap, i));
                        open = -1;
                    }
                    if (open < 0) {
                        open = i;
                        off = o;
                    }
                    last = pc.base + sub_end - 1;
                    x = sub_end;
                }
                x = NextByte(m, x, pc.x1, false);
            }
            if (open >= 0) close(cap);
        };
        for (int k = comp.row_begin; k < comp.row_end; ++k) {
            band->row_dual[k] = static_cast<int>(band->dual.size());
            band->row_primal[k] = static_cast<int>(band->primal.size());
            if (k + 1 == comp.row_end) break;  // the padding row below: no node, no variable
            const SpanRow& r = band->rows[k];
            for (int p = r.piece_begin; p < r.piece_end; ++p) {
                const RowPiece& pc = band->pieces[p];
                const int stored_end = pc.base + pc.x1 + kSlack;
                runs(pc, band->rows[k + 1], stored_end - 1,  // nodes read u at i + 1
                     band->node.data(), [&](int i0, int i1, int down) {
                         band->dual.push_back({i0, i1, down});
                     });
            }
            if (k == comp.row_begin) continue;
            for (int p = r.piece_begin; p < r.piece_end; ++p) {
                const RowPiece& pc = band->pieces[p];
                const int stored_end = pc.base + pc.x1 + kSlack;
                runs(pc, band->rows[k - 1], stored_end, band->var.data(),
                     [&](int i0, int i1, int up) {
                         band->primal.push_back({i0, i1, up, static_cast<int>(ci)});
                     });
            }
        }
    }
    band->row_dual.back() = static_cast<int>(band->dual.size());
    band->row_primal.back() = static_cast<int>(band->primal.size());
    band->dual_energy.assign(band->dual.size(), 0.0);
    band->dual_gap.assign(band->dual.size(), 0.0);
    band->primal_energy.assign(band->primal.size(), 0.0);
    band->primal_gap.assign(band->primal.size(), 0.0);
    band->span_change.assign(band->primal.size(), 0.f);
}

void WriteBack(const Band& band, cv::Mat* out) {
    const std::size_t n = static_cast<std::size_t>(band.size);
    const int C = band.channels;
    for (const BandComponent& comp : band.components) {
        ForStoredPixels(band, comp, out->cols, out->rows, [&](int y, int x, int i) {
            if (!band.var[i]) return;
            float* row = out->ptr<float>(y);
            for (int c = 0; c < C; ++c) row[x * C + c] = band.u[c * n + i];
        });
    }
}

void BandGradient(const Band& band, const float* u, float* gx, float* gy) {
    std::fill(gx, gx + band.size, 0.f);
    std::fill(gy, gy + band.size, 0.f);
    for (const DualSpan& s : band.dual) {
        for (int i = s.i0; i < s.i1; ++i) {
            if (band.edge[i] & 1) gx[i] = u[i + 1] - u[i];
            if (band.edge[i] & 2) gy[i] = u[i + s.down] - u[i];
        }
    }
}

void BandDivergence(const Band& band, const float* px, const float* py, float* div) {
    std::fill(div, div + band.size, 0.f);
    for (const PrimalSpan& s : band.primal) {
        for (int i = s.i0; i < s.i1; ++i) div[i] = px[i] - px[i - 1] + py[i] - py[i + s.up];
    }
}

}  // namespace vantage::dibr_internal
