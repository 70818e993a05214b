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

// Calls f(k) for k in [k0, k1): in parallel chunks of rows when `parallel` (f must then write
// only what belongs to row k), else in order.
template <typename F>
void ForRows(int k0, int k1, bool parallel, F&& f) {
    if (!parallel) {
        for (int k = k0; k < k1; ++k) f(k);
        return;
    }
    tbb::parallel_for(tbb::blocked_range<int>(k0, k1, 8), [&](const tbb::blocked_range<int>& r) {
        for (int k = r.begin(); k != r.end(); ++k) f(k);
    });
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

   private:
    const RowPiece* p_;
    const RowPiece* end_;
};

// Push-pull interpolation (Gortler et al. 1996) over the bounding box of the component's rows:
// 2x2 means of the known pixels up to the first level without a gap, then every gap takes the
// bilinear interpolation of the coarser level (pixel-centre aligned). Writes the unknown
// variables of the component into band->tmp (interleaved), clamped to the box.
//
// The finest level is the image itself: level 1 is pushed straight from the image and the
// known mask, and the pull to the finest level is evaluated at the component's unknown
// variables only, so the set-up costs one pass over the box, not a copy of it and a pass over
// every pixel of it.
void PushPull(const BandInputs& in, const BandComponent& comp, Band* band) {
    const int W = in.image->cols, H = in.image->rows, C = in.channels;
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
    float* v = band->pyr.data();
    std::uint8_t* w = band->pyr_w.data();
    // The component has unknown pixels, so the finest level is never complete.
    bool complete = nlev == 1;
    int top = 0;
    if (nlev > 1) {
        // Level 1 from the image: the mean of the known pixels of each 2x2 block, summed in
        // the order (0, 0), (1, 0), (0, 1), (1, 1) as the coarser levels are.
        const Level& g = levels[1];
        std::atomic<bool> all_known{true};
        ForRows(0, g.h, ParallelSetUp(in, comp), [&](int y) {
            float* const vv = v;  // local copies: the byte stores would reload them
            std::uint8_t* const ww = w;
            bool row_complete = true;
            const int fy0 = by0 + 2 * y, fy1 = std::min(fy0 + 1, by1 - 1);
            const std::uint8_t* k0 = (*in.known)[fy0];
            const std::uint8_t* k1 = (*in.known)[fy1];
            const float* i0 = in.image->ptr<float>(fy0);
            const float* i1 = in.image->ptr<float>(fy1);
            const bool two_rows = fy1 > fy0;
            for (int x = 0; x < g.w; ++x) {
                const int xa = bx0 + 2 * x, xb = std::min(xa + 1, bx1 - 1);
                // Selects, not branches: the blocks' known patterns are irregular. A block
                // cut by the box's edge counts its pixels inside the box once.
                const bool a = k0[xa] != 0, b = xb > xa && k0[xb] != 0;
                const bool c = two_rows && k1[xa] != 0, d = two_rows && xb > xa && k1[xb] != 0;
                const int cnt = int(a) + int(b) + int(c) + int(d);
                const std::size_t j = static_cast<std::size_t>(y) * g.w + x;
                ww[j] = cnt > 0;
                row_complete = row_complete && cnt > 0;
                const float n = static_cast<float>(std::max(cnt, 1));
                for (int ch = 0; ch < C; ++ch) {
                    float sum = 0.f;
                    sum += a ? i0[xa * C + ch] : 0.f;
                    sum += b ? i0[xb * C + ch] : 0.f;
                    sum += c ? i1[xa * C + ch] : 0.f;
                    sum += d ? i1[xb * C + ch] : 0.f;
                    vv[j * C + ch] = sum / n;
                }
            }
            if (!row_complete) all_known.store(false, std::memory_order_relaxed);
        });
        complete = all_known.load();
        top = 1;
    }
    while (!complete && top + 1 < nlev) {
        const Level& f = levels[top];
        const Level& g = levels[top + 1];
        complete = true;
        for (int y = 0; y < g.h; ++y) {
            for (int x = 0; x < g.w; ++x) {
                float sum[kMaxChannels] = {};
                int cnt = 0;
                for (int dy = 0; dy < 2; ++dy) {
                    for (int dx = 0; dx < 2; ++dx) {
                        const int fy = 2 * y + dy, fx = 2 * x + dx;
                        if (fy >= f.h || fx >= f.w) continue;
                        const std::size_t j = f.off + static_cast<std::size_t>(fy) * f.w + fx;
                        if (!w[j]) continue;
                        ++cnt;
                        for (int c = 0; c < C; ++c) sum[c] += v[j * C + c];
                    }
                }
                const std::size_t j = g.off + static_cast<std::size_t>(y) * g.w + x;
                w[j] = cnt > 0;
                if (cnt == 0) {
                    complete = false;
                    for (int c = 0; c < C; ++c) v[j * C + c] = 0.f;
                    continue;
                }
                for (int c = 0; c < C; ++c) v[j * C + c] = sum[c] / static_cast<float>(cnt);
            }
        }
        ++top;
    }
    // The bilinear pull of level l + 1 at pixel (x, y) of level l, channel c.
    const auto pull = [&](int l, int x, int y, int c) {
        const Level& g = levels[l + 1];
        const float cy = 0.5f * y - 0.25f;
        const int y0 = static_cast<int>(std::floor(cy));
        const float ty = cy - static_cast<float>(y0);
        const int ya = std::clamp(y0, 0, g.h - 1), yb = std::clamp(y0 + 1, 0, g.h - 1);
        const float cx = 0.5f * x - 0.25f;
        const int x0 = static_cast<int>(std::floor(cx));
        const float tx = cx - static_cast<float>(x0);
        const int xa = std::clamp(x0, 0, g.w - 1), xb = std::clamp(x0 + 1, 0, g.w - 1);
        const std::size_t a = g.off + static_cast<std::size_t>(ya) * g.w;
        const std::size_t b = g.off + static_cast<std::size_t>(yb) * g.w;
        const float top_v = (1 - tx) * v[(a + xa) * C + c] + tx * v[(a + xb) * C + c];
        const float bot_v = (1 - tx) * v[(b + xa) * C + c] + tx * v[(b + xb) * C + c];
        return (1 - ty) * top_v + ty * bot_v;
    };
    for (int l = top; l-- > 1;) {
        const Level& f = levels[l];
        for (int y = 0; y < f.h; ++y) {
            for (int x = 0; x < f.w; ++x) {
                const std::size_t j = f.off + static_cast<std::size_t>(y) * f.w + x;
                if (w[j]) continue;
                for (int c = 0; c < C; ++c) v[j * C + c] = pull(l, x, y, c);
            }
        }
    }
    ForStoredPixels(
        *band, comp, W, H,
        [&](int y, int x, int i) {
            if (!band->var[i] || (*in.known)(y, x)) return;
            for (int c = 0; c < C; ++c) {
                band->tmp[static_cast<std::size_t>(i) * C + c] = std::clamp(
                    nlev > 1 ? pull(0, x - bx0, y - by0, c) : 0.f, comp.lo[c], comp.hi[c]);
            }
        },
        ParallelSetUp(in, comp));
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
    sx.clear();
    sy.clear();
    shrink.clear();
    tau.clear();
    lambda.clear();
    var.clear();
    edge.clear();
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
    const int W = image.cols, H = image.rows, C = in.channels;
    const int vy0 = bbox.y, vy1 = bbox.y + bbox.height - 1;
    band->channels = C;
    band->preconditioned = in.preconditioned;

    // Box of the known values among the 8 neighbours of the variables (and of the known
    // variables themselves, with a data term); a constant box needs no band at all. The runs
    // of variables of each row are collected on the way.
    BandComponent comp;
    comp.label = label;
    for (int c = 0; c < C; ++c) {
        comp.lo[c] = std::numeric_limits<float>::infinity();
        comp.hi[c] = -std::numeric_limits<float>::infinity();
    }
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
    // The 8 neighbours of a run's variables are the rows above, at and below it, one column
    // wider on either side.
    for (int y = vy0; y <= vy1; ++y) {
        for (int j = run_rows[y - vy0]; j < run_rows[y - vy0 + 1]; ++j) {
            const int x0 = std::max(runs[j].lo - 1, 0), x1 = std::min(runs[j].hi + 1, W - 1);
            for (int yy = std::max(y - 1, 0); yy <= std::min(y + 1, H - 1); ++yy) {
                const std::uint8_t* kn = known[yy];
                const float* img = image.ptr<float>(yy);
                for (int xx = x0; xx <= x1; ++xx) {
                    if (!kn[xx]) continue;
                    for (int c = 0; c < C; ++c) {
                        comp.lo[c] = std::min(comp.lo[c], img[xx * C + c]);
                        comp.hi[c] = std::max(comp.hi[c], img[xx * C + c]);
                    }
                }
            }
        }
    }
    bool is_constant = true;
    for (int c = 0; c < C; ++c) {
        if (!(comp.lo[c] <= comp.hi[c])) comp.lo[c] = comp.hi[c] = 0.f;  // no known neighbour
        is_constant = is_constant && comp.lo[c] == comp.hi[c];
        constant[c] = comp.lo[c];
    }
    if (is_constant) return false;

    // The pixels row y stores: its nodes and the pixel right of each (the x difference reads
    // u(x + 1)), its variables and the pixel left of each (the divergence reads p(x - 1)), the
    // nodes of the row above (their y difference reads u(y, x)) and the variables of the row
    // below (their divergence reads p(y, x)). Node (y, x) touches the variables (y, x), (y, x + 1)
    // and (y + 1, x). Stored pixels at most kMergeGap apart make one piece, as the kernels' spans
    // do, so that a span never leaves its piece. They are marked on a row of flags over the
    // box's columns and one on either side (padding: columns -1 and width may be stored).
    std::vector<std::uint8_t>& cover = band->cover;
    const int cx0 = bbox.x - 1, cw = bbox.width + 2;
    cover.assign(cw, 0);
    const auto mark = [&](int lo, int hi) {
        std::fill(cover.begin() + (lo - cx0), cover.begin() + (hi - cx0 + 1), std::uint8_t{1});
    };
    const auto add_vars = [&](int y, int dlo, int dhi) {
        if (y < vy0 || y > vy1) return;
        for (int j = run_rows[y - vy0]; j < run_rows[y - vy0 + 1]; ++j) {
            mark(runs[j].lo + dlo, runs[j].hi + dhi);
        }
    };
    const auto add_nodes = [&](int y, int dhi) {
        if (y < 0 || y >= H) return;
        if (y >= vy0 && y <= vy1) {
            for (int j = run_rows[y - vy0]; j < run_rows[y - vy0 + 1]; ++j) {
                mark(std::max(runs[j].lo - 1, 0), runs[j].hi + dhi);
            }
        }
        add_vars(y + 1, 0, dhi);
    };
    const int nrows = bbox.height + 2;
    comp.row_begin = static_cast<int>(band->rows.size());
    comp.row_end = comp.row_begin + nrows;
    const int first = band->size;
    int size = band->size;
    for (int k = 0; k < nrows; ++k) {
        const int y = vy0 - 1 + k;
        add_nodes(y, 1);
        add_vars(y, -1, 0);
        add_nodes(y - 1, 0);
        add_vars(y + 1, 0, 0);
        SpanRow r;
        r.y = y;
        r.piece_begin = static_cast<int>(band->pieces.size());
        for (int j = 0; j < cw;) {
            if (!cover[j]) {
                ++j;
                continue;
            }
            const int lo = j;
            int hi = j;  // last marked column of the piece (flag index)
            for (int gap = 0; j < cw && gap <= kMergeGap; ++j) {
                if (cover[j]) {
                    hi = j;
                    gap = 0;
                    cover[j] = 0;
                } else {
                    ++gap;
                }
            }
            j = hi + 1;
            // kSlack slots of slack after the piece: a span rounded up over them reads u at
            // i + 1 here and, as this piece holds the nodes above the next row's variables and
            // the pixels below the previous row's nodes, u at i + down and p at i + up inside
            // the neighbouring rows' slack. Slack stays zero: no radius, no tau.
            band->pieces.push_back(RowPiece{cx0 + lo, cx0 + hi + 1, size - (cx0 + lo)});
            size += hi + 1 - lo + kSlack;
        }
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
        std::uint8_t* const var = band->var.data();
        std::uint8_t* const edge = band->edge.data();
        const std::uint8_t* const kn = known[y];
        const float* const img = image.ptr<float>(y);
        const int* const lab = labels[y];
        const int* const lab_below = y + 1 < H ? labels[y + 1] : nullptr;
        const float* const wr = has_w ? (*in.weights)[y] : nullptr;
        const int edge_y = y + 1 < H ? 2 : 0;
        for (int p = r.piece_begin; p < r.piece_end; ++p) {
            const RowPiece& pc = band->pieces[p];
            for (int x = std::max(pc.x0, 0); x < std::min(pc.x1, W); ++x) {
                const std::size_t i = static_cast<std::size_t>(pc.base + x);
                if (kn[x]) {
                    for (int c = 0; c < C; ++c) tmp[i * C + c] = fv[i * C + c] = img[x * C + c];
                }
                const bool v = lab[x] == label;
                var[i] = v;
                if (v && kn[x] && in.data_term) lambda[i] = 1.f;
                edge[i] = static_cast<std::uint8_t>((x + 1 < W ? 1 : 0) | edge_y);
                if (v || (x + 1 < W && lab[x + 1] == label) ||
                    (lab_below != nullptr && lab_below[x] == label)) {
                    radius[i] = wr ? wr[x] : 1.f;
                }
            }
        }
    });

    // Unit steps: sx, sy hold g / n_var (preconditioned) or 1, shrink the factor k of
    // shrink = 1 / (1 + k alpha / s), tau 1 / sum of g (preconditioned) or 1. The pixel below
    // an active node and the node above a variable are stored (see the pieces above).
    ForRows(comp.row_begin, comp.row_end - 1, parallel, [&](int k) {
        // The arrays through local pointers: the byte arrays would otherwise make every store
        // reload them from the band.
        const float* const radius = band->radius.data();
        const std::uint8_t* const edge = band->edge.data();
        const std::uint8_t* const var = band->var.data();
        float* const sx = band->sx.data();
        float* const sy = band->sy.data();
        float* const shrink = band->shrink.data();
        float* const tau = band->tau.data();
        const SpanRow& r = band->rows[k];
        const int y = r.y;
        if (y < 0 || y >= H) return;  // padding outside the image: no node, no variable
        PieceCursor below(*band, band->rows[k + 1]);
        for (int p = r.piece_begin; p < r.piece_end; ++p) {
            const RowPiece& pc = band->pieces[p];
            for (int x = std::max(pc.x0, 0); x < std::min(pc.x1, W); ++x) {
                const int i = pc.base + x;
                const float g = radius[i];
                if (g <= 0.f) continue;
                const bool ex = (edge[i] & 1) != 0, ey = (edge[i] & 2) != 0;
                const RowPiece* b = ey ? below.At(x) : nullptr;
                const int vx = ex ? int(var[i]) + int(var[i + 1]) : 0;
                const int vy = b ? int(var[i]) + int(var[b->base + x]) : 0;
                const int nv = std::max(std::max(vx, vy), 1);
                const float s = in.preconditioned ? g / static_cast<float>(nv) : 1.f;
                sx[i] = ex ? s : 0.f;
                sy[i] = ey ? s : 0.f;
                shrink[i] = in.preconditioned ? 1.f / static_cast<float>(nv) : 1.f / g;
            }
        }
        if (k == comp.row_begin) return;  // the padding row above has no variable
        PieceCursor above(*band, band->rows[k - 1]);
        for (int p = r.piece_begin; p < r.piece_end; ++p) {
            const RowPiece& pc = band->pieces[p];
            for (int x = std::max(pc.x0, 0); x < std::min(pc.x1, W); ++x) {
                const int i = pc.base + x;
                if (!var[i]) continue;
                if (in.preconditioned) {
                    const std::uint8_t e = edge[i];
                    float colsum = 0.f;
                    if (e & 1) colsum += radius[i];
                    if (e & 2) colsum += radius[i];
                    if (x > 0) colsum += radius[i - 1];
                    if (y > 0) {
                        const RowPiece* a = above.At(x);
                        if (a) colsum += radius[a->base + x];
                    }
                    tau[i] = colsum > 0.f ? 1.f / colsum : 0.f;
                } else {
                    tau[i] = 1.f;
                }
            }
        }
    });
    if (!in.initial || in.initial_partial) {
        if (push_pull) {
            PushPull(in, comp, band);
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
    for_range(0, n, [&](std::size_t i0, std::size_t i1) {
        for (std::size_t i = i0; i < i1; ++i) {
            for (int c = 0; c < C; ++c) {
                band->u[c * n + i] = band->tmp[i * C + c];
                f[c * n + i] = band->f[i * C + c];
            }
        }
    });
    band->f.swap(f);
    const bool data = lambda > 0.f;
    if (data) {
        band->c1.assign(n, 1.f);
        band->c2.assign(n * C, 0.f);
    }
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
        // Runs of members of piece pc at most kMergeGap apart whose neighbours in the row
        // `next` (below or above) lie in one piece of it, each rounded up to whole vectors but
        // not past cap nor into the next run. emit(i0, i1, offset to the neighbour row).
        const auto runs = [&](const RowPiece& pc, const SpanRow& next, int cap, auto&& member,
                              auto&& emit) {
            PieceCursor other(*band, next);
            int open = -1, last = -1, off = 0;
            const auto close = [&](int limit) {
                const int rounded = open + (last + 1 - open + kLanes - 1) / kLanes * kLanes;
                emit(open, std::min(rounded, limit), off);
            };
            for (int x = pc.x0; x < pc.x1; ++x) {
                const int i = pc.base + x;
                if (!member(i)) continue;
                const RowPiece* q = other.At(x);
                // Every member's neighbour is stored; a member without one would read outside
                // the band, so it cannot be: it ends the run and starts none.
                const int o = q ? q->base - pc.base : 0;
                if (open >= 0 && (i - last > kMergeGap + 1 || o != off || !q)) {
                    close(std::min(cap, i));
                    open = -1;
                }
                if (!q) continue;
                if (open < 0) {
                    open = i;
                    off = o;
                }
                last = i;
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
                runs(
                    pc, band->rows[k + 1], stored_end - 1,  // nodes read u at i + 1
                    [&](int i) { return band->radius[i] > 0.f; },
                    [&](int i0, int i1, int down) {
                        band->dual.push_back({i0, i1, down});
                    });
            }
            if (k == comp.row_begin) continue;
            for (int p = r.piece_begin; p < r.piece_end; ++p) {
                const RowPiece& pc = band->pieces[p];
                const int stored_end = pc.base + pc.x1 + kSlack;
                runs(
                    pc, band->rows[k - 1], stored_end, [&](int i) { return band->var[i] != 0; },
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
