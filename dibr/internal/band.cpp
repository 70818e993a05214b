#include "dibr/internal/band.h"

#include <algorithm>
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

// Push-pull interpolation (Gortler et al. 1996) over the bounding box of the component's rows:
// 2x2 means of the known pixels up to the first level without a gap, then every gap takes the
// bilinear interpolation of the coarser level (pixel-centre aligned). Writes the unknown
// variables of the component into band->tmp (interleaved), clamped to the box.
void PushPull(const BandInputs& in, const BandComponent& comp, Band* band) {
    const int W = in.image->cols, H = in.image->rows, C = in.channels;
    int bx0 = W, bx1 = 0, by0 = H, by1 = 0;
    for (int k = comp.row_begin; k < comp.row_end; ++k) {
        const SpanRow& r = band->rows[k];
        if (r.y < 0 || r.y >= H) continue;
        bx0 = std::min(bx0, std::max(r.x0, 0));
        bx1 = std::max(bx1, std::min(r.x1, W));
        by0 = std::min(by0, r.y);
        by1 = std::max(by1, r.y + 1);
    }
    struct Level {
        int w, h;
        std::size_t off;
    };
    Level levels[32];
    int nlev = 1;
    levels[0] = {bx1 - bx0, by1 - by0, 0};
    std::size_t total = static_cast<std::size_t>(levels[0].w) * levels[0].h;
    while ((levels[nlev - 1].w > 1 || levels[nlev - 1].h > 1) && nlev < 32) {
        const Level& l = levels[nlev - 1];
        levels[nlev] = {(l.w + 1) / 2, (l.h + 1) / 2, total};
        total += static_cast<std::size_t>(levels[nlev].w) * levels[nlev].h;
        ++nlev;
    }
    band->pyr.assign(total * C, 0.f);
    band->pyr_w.assign(total, 0);
    float* v = band->pyr.data();
    std::uint8_t* w = band->pyr_w.data();
    bool complete = true;
    for (int y = 0; y < levels[0].h; ++y) {
        const float* img = in.image->ptr<float>(by0 + y);
        const std::uint8_t* kn = (*in.known)[by0 + y];
        for (int x = 0; x < levels[0].w; ++x) {
            const std::size_t j = static_cast<std::size_t>(y) * levels[0].w + x;
            if (!kn[bx0 + x]) {
                complete = false;
                continue;
            }
            w[j] = 1;
            for (int c = 0; c < C; ++c) v[j * C + c] = img[(bx0 + x) * C + c];
        }
    }
    int top = 0;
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
                if (cnt == 0) {
                    complete = false;
                    continue;
                }
                w[j] = 1;
                for (int c = 0; c < C; ++c) v[j * C + c] = sum[c] / static_cast<float>(cnt);
            }
        }
        ++top;
    }
    for (int l = top; l-- > 0;) {
        const Level& f = levels[l];
        const Level& g = levels[l + 1];
        for (int y = 0; y < f.h; ++y) {
            const float cy = 0.5f * y - 0.25f;
            const int y0 = static_cast<int>(std::floor(cy));
            const float ty = cy - static_cast<float>(y0);
            const int ya = std::clamp(y0, 0, g.h - 1), yb = std::clamp(y0 + 1, 0, g.h - 1);
            for (int x = 0; x < f.w; ++x) {
                const std::size_t j = f.off + static_cast<std::size_t>(y) * f.w + x;
                if (w[j]) continue;
                const float cx = 0.5f * x - 0.25f;
                const int x0 = static_cast<int>(std::floor(cx));
                const float tx = cx - static_cast<float>(x0);
                const int xa = std::clamp(x0, 0, g.w - 1), xb = std::clamp(x0 + 1, 0, g.w - 1);
                const std::size_t a = g.off + static_cast<std::size_t>(ya) * g.w;
                const std::size_t b = g.off + static_cast<std::size_t>(yb) * g.w;
                for (int c = 0; c < C; ++c) {
                    const float top_v = (1 - tx) * v[(a + xa) * C + c] + tx * v[(a + xb) * C + c];
                    const float bot_v = (1 - tx) * v[(b + xa) * C + c] + tx * v[(b + xb) * C + c];
                    v[j * C + c] = (1 - ty) * top_v + ty * bot_v;
                }
            }
        }
    }
    for (int k = comp.row_begin; k < comp.row_end; ++k) {
        const SpanRow& r = band->rows[k];
        for (int x = r.primal_x0; x < r.primal_x1; ++x) {
            const int i = r.base + x;
            if (!band->var[i] || (*in.known)(r.y, x)) continue;
            const std::size_t j = static_cast<std::size_t>(r.y - by0) * levels[0].w + (x - bx0);
            for (int c = 0; c < C; ++c) {
                band->tmp[static_cast<std::size_t>(i) * C + c] =
                    std::clamp(v[j * C + c], comp.lo[c], comp.hi[c]);
            }
        }
    }
}

// Cold start: the middle of the box.
void MidFill(const BandInputs& in, const BandComponent& comp, Band* band) {
    const int C = in.channels;
    for (int k = comp.row_begin; k < comp.row_end; ++k) {
        const SpanRow& r = band->rows[k];
        for (int x = r.primal_x0; x < r.primal_x1; ++x) {
            const int i = r.base + x;
            if (!band->var[i] || (*in.known)(r.y, x)) continue;
            for (int c = 0; c < C; ++c) {
                band->tmp[static_cast<std::size_t>(i) * C + c] = 0.5f * (comp.lo[c] + comp.hi[c]);
            }
        }
    }
}

// Warm start from a given image (the coarse level of a pyramid solve), clamped to the box.
void InitialFill(const BandInputs& in, const BandComponent& comp, Band* band) {
    const int C = in.channels;
    for (int k = comp.row_begin; k < comp.row_end; ++k) {
        const SpanRow& r = band->rows[k];
        if (r.primal_x0 >= r.primal_x1) continue;
        const float* init = in.initial->ptr<float>(r.y);
        const std::uint8_t* kn = (*in.known)[r.y];
        for (int x = r.primal_x0; x < r.primal_x1; ++x) {
            const int i = r.base + x;
            if (!band->var[i] || kn[x]) continue;
            for (int c = 0; c < C; ++c) {
                const float g = init[x * C + c];
                if (!std::isfinite(g)) continue;  // initial_partial: keeps the fill under it
                band->tmp[static_cast<std::size_t>(i) * C + c] =
                    std::clamp(g, comp.lo[c], comp.hi[c]);
            }
        }
    }
}

}  // namespace

void Band::Clear() {
    size = 0;
    components.clear();
    rows.clear();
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
    const cv::Mat1i& labels = *in.labels;
    const cv::Mat1b& known = *in.known;
    const bool has_w = in.weights && !in.weights->empty();
    const int W = image.cols, H = image.rows, C = in.channels;
    const int vy0 = bbox.y, vy1 = bbox.y + bbox.height - 1;
    band->channels = C;
    band->preconditioned = in.preconditioned;
    auto is_var = [&](int y, int x) {
        return y >= 0 && y < H && x >= 0 && x < W && labels(y, x) == label;
    };

    // Box of the known values among the 8 neighbours of the variables (and of the known
    // variables themselves, with a data term); a constant box needs no band at all.
    BandComponent comp;
    comp.label = label;
    for (int c = 0; c < C; ++c) {
        comp.lo[c] = std::numeric_limits<float>::infinity();
        comp.hi[c] = -std::numeric_limits<float>::infinity();
    }
    std::vector<Interval>& var_rows = band->var_rows;
    var_rows.assign(bbox.height, Interval());
    for (int y = vy0; y <= vy1; ++y) {
        const int* lab = labels[y];
        Interval& iv = var_rows[y - vy0];
        for (int x = bbox.x; x < bbox.x + bbox.width; ++x) {
            if (lab[x] != label) continue;
            iv.Add(x, x);
            ++comp.num_variables;
            for (int yy = std::max(y - 1, 0); yy <= std::min(y + 1, H - 1); ++yy) {
                const std::uint8_t* kn = known[yy];
                const float* img = image.ptr<float>(yy);
                for (int xx = std::max(x - 1, 0); xx <= std::min(x + 1, W - 1); ++xx) {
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

    auto vars = [&](int y) { return (y < vy0 || y > vy1) ? Interval() : var_rows[y - vy0]; };
    // Nodes touching a variable of row y: (y, x - 1), (y, x) and (y - 1, x).
    auto nodes = [&](int y) {
        Interval iv;
        if (y < 0 || y >= H) return iv;
        const Interval a = vars(y), b = vars(y + 1);
        if (!a.empty()) iv.Add(std::max(a.lo - 1, 0), a.hi);
        if (!b.empty()) iv.Add(b.lo, b.hi);
        return iv;
    };

    const int nrows = bbox.height + 2;
    comp.row_begin = static_cast<int>(band->rows.size());
    comp.row_end = comp.row_begin + nrows;
    const int first = band->size;
    int size = band->size;
    for (int k = 0; k < nrows; ++k) {
        const int y = vy0 - 1 + k;
        const Interval nd = nodes(y), pr = vars(y);
        Interval st;
        if (!nd.empty()) st.Add(nd.lo, nd.hi + 1);  // reads u(x + 1)
        if (!pr.empty()) st.Add(pr.lo - 1, pr.hi);  // reads p(x - 1)
        st.Add(nodes(y - 1));                       // the row above reads u(y, x)
        st.Add(vars(y + 1));                        // the row below reads p(y, x)
        SpanRow r;
        r.y = y;
        r.x0 = st.lo;
        r.x1 = st.hi + 1;
        r.base = size - st.lo;
        r.dual_x0 = nd.empty() ? 0 : nd.lo;
        r.dual_x1 = nd.empty() ? 0 : nd.hi + 1;
        r.primal_x0 = pr.empty() ? 0 : pr.lo;
        r.primal_x1 = pr.empty() ? 0 : pr.hi + 1;
        band->rows.push_back(r);
        // kLanes - 1 slots of slack after the row: a span rounded up over them reads u at
        // i + 1 here and, as this row holds the nodes above the next row's variables and the
        // pixels below the previous row's nodes, u at i + down and p at i + up inside the
        // neighbouring rows' slack. Slack stays zero: no radius, no tau.
        size += r.x1 - r.x0 + kSlack;
    }
    band->size = size;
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
    for (int k = comp.row_begin; k < comp.row_end; ++k) {
        const SpanRow& r = band->rows[k];
        const int y = r.y;
        if (y < 0 || y >= H) continue;  // padding: zeros
        const float* img = image.ptr<float>(y);
        const float* wrow = has_w ? (*in.weights)[y] : nullptr;
        const std::uint8_t* kn = known[y];
        const int* lab = labels[y];
        for (int x = std::max(r.x0, 0); x < std::min(r.x1, W); ++x) {
            const std::size_t i = static_cast<std::size_t>(r.base + x);
            if (kn[x]) {
                for (int c = 0; c < C; ++c)
                    band->tmp[i * C + c] = band->f[i * C + c] = img[x * C + c];
            }
            const bool v = lab[x] == label;
            band->var[i] = v;
            if (v && kn[x] && in.data_term) band->lambda[i] = 1.f;
            band->edge[i] = static_cast<std::uint8_t>((x + 1 < W ? 1 : 0) | (y + 1 < H ? 2 : 0));
            if (x >= r.dual_x0 && x < r.dual_x1 && (v || is_var(y, x + 1) || is_var(y + 1, x))) {
                band->radius[i] = wrow ? wrow[x] : 1.f;
            }
        }
    }

    // Unit steps: sx, sy hold g / n_var (preconditioned) or 1, shrink the factor k of
    // shrink = 1 / (1 + k alpha / s), tau 1 / sum of g (preconditioned) or 1.
    for (int k = comp.row_begin; k + 1 < comp.row_end; ++k) {
        const SpanRow& r = band->rows[k];
        const int y = r.y;
        const int down = band->rows[k + 1].base - r.base;
        for (int x = r.dual_x0; x < r.dual_x1; ++x) {
            const int i = r.base + x;
            const float g = band->radius[i];
            if (g <= 0.f) continue;
            const bool ex = (band->edge[i] & 1) != 0, ey = (band->edge[i] & 2) != 0;
            const int vx = ex ? int(band->var[i]) + int(band->var[i + 1]) : 0;
            const int vy = ey ? int(band->var[i]) + int(band->var[i + down]) : 0;
            const int nv = std::max(std::max(vx, vy), 1);
            const float s = in.preconditioned ? g / static_cast<float>(nv) : 1.f;
            band->sx[i] = ex ? s : 0.f;
            band->sy[i] = ey ? s : 0.f;
            band->shrink[i] = in.preconditioned ? 1.f / static_cast<float>(nv) : 1.f / g;
        }
        if (k == comp.row_begin) continue;  // the padding row above has no variable
        const int up = band->rows[k - 1].base - r.base;
        for (int x = r.primal_x0; x < r.primal_x1; ++x) {
            const int i = r.base + x;
            if (!band->var[i]) continue;
            if (in.preconditioned) {
                const std::uint8_t e = band->edge[i];
                float colsum = 0.f;
                if (e & 1) colsum += band->radius[i];
                if (e & 2) colsum += band->radius[i];
                if (x > 0) colsum += band->radius[i - 1];
                if (y > 0) colsum += band->radius[i + up];
                band->tau[i] = colsum > 0.f ? 1.f / colsum : 0.f;
            } else {
                band->tau[i] = 1.f;
            }
        }
    }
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

void Finalize(float step_scale,
              float scale_factor,
              float tau0,
              float sigma0,
              float huber_alpha,
              float lambda,
              Band* band) {
    const std::size_t n = static_cast<std::size_t>(band->size);
    const int C = band->channels;
    // Planar channels.
    for (auto* v : {&band->u, &band->ubar, &band->px, &band->py}) v->assign(n * C, 0.f);
    std::vector<float> f(n * C);
    for (std::size_t i = 0; i < n; ++i) {
        for (int c = 0; c < C; ++c) {
            band->u[c * n + i] = band->tmp[i * C + c];
            f[c * n + i] = band->f[i * C + c];
        }
    }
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
        const int i0 = band->rows[comp.row_begin].base + band->rows[comp.row_begin].x0;
        const SpanRow& last = band->rows[comp.row_end - 1];
        const int i1 = last.base + last.x1;
        for (int i = i0; i < i1; ++i) {
            band->sx[i] *= sig;
            band->sy[i] *= sig;
            band->tau[i] *= ts;
            band->shrink[i] = 1.f / (1.f + band->shrink[i] * ka);
            band->lambda[i] *= lambda;
            if (data) {
                const float tl = band->tau[i] * band->lambda[i];
                band->c1[i] = 1.f / (1.f + tl);
                for (int c = 0; c < C; ++c) {
                    band->c2[c * n + i] = tl * band->f[c * n + i] * band->c1[i];
                }
            }
        }
        // The kernels iterate only runs of active nodes and of variables: a row of a ring or of
        // a large component spans much more than its variables. Runs at most kMergeGap apart
        // are merged (inactive nodes keep p = 0: zero radius; fixed pixels keep their value:
        // zero tau), and each span is rounded up to whole vectors over the row's inactive
        // nodes, fixed pixels and slack, so no scalar remainder loop runs.
        // Runs of members of [begin, end) at most kMergeGap apart, each rounded up to whole
        // vectors but not past cap.
        const auto runs = [](int begin, int end, int cap, auto&& member, auto&& emit) {
            int open = -1, last = -1;
            const auto close = [&] {
                const int rounded = open + (last + 1 - open + kLanes - 1) / kLanes * kLanes;
                emit(open, std::min(rounded, cap));
            };
            for (int i = begin; i < end; ++i) {
                if (!member(i)) continue;
                if (open >= 0 && i - last > kMergeGap + 1) {
                    close();
                    open = -1;
                }
                if (open < 0) open = i;
                last = i;
            }
            if (open >= 0) close();
        };
        for (int k = comp.row_begin; k < comp.row_end; ++k) {
            band->row_dual[k] = static_cast<int>(band->dual.size());
            band->row_primal[k] = static_cast<int>(band->primal.size());
            if (k + 1 == comp.row_end) break;  // the padding row below: no node, no variable
            const SpanRow& r = band->rows[k];
            const int down = band->rows[k + 1].base - r.base;
            const int stored_end = r.base + r.x1 + kSlack;
            runs(
                r.base + r.dual_x0, r.base + r.dual_x1, stored_end - 1,  // nodes read u at i + 1
                [&](int i) { return band->radius[i] > 0.f; },
                [&](int i0, int i1) {
                    band->dual.push_back({i0, i1, down});
                });
            if (k == comp.row_begin) continue;
            const int up = band->rows[k - 1].base - r.base;
            runs(
                r.base + r.primal_x0, r.base + r.primal_x1, stored_end,
                [&](int i) { return band->var[i] != 0; },
                [&](int i0, int i1) {
                    band->primal.push_back({i0, i1, up, static_cast<int>(ci)});
                });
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
    for (const SpanRow& r : band.rows) {
        if (r.primal_x0 >= r.primal_x1) continue;
        float* row = out->ptr<float>(r.y);
        for (int x = r.primal_x0; x < r.primal_x1; ++x) {
            const int i = r.base + x;
            if (!band.var[i]) continue;
            for (int c = 0; c < C; ++c) row[x * C + c] = band.u[c * n + i];
        }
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
