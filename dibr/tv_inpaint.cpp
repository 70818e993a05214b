#include "dibr/tv_inpaint.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>
#include <tbb/parallel_reduce.h>
#include <tbb/task_arena.h>
#include <tbb/task_group.h>

#include <algorithm>
#include <atomic>
#include <cfloat>
#include <chrono>
#include <cmath>
#include <limits>
#include <mutex>
#include <numeric>
#include <opencv2/imgproc.hpp>
#include <type_traits>
#include <vector>

#include "dibr/internal/band.h"
#include "dibr/internal/components.h"
#include "dibr/internal/dual_repair.h"

#if defined(__GNUC__) && !defined(__clang__)
#define VANTAGE_IVDEP _Pragma("GCC ivdep")
#elif defined(__clang__)
#define VANTAGE_IVDEP _Pragma("clang loop vectorize(assume_safety)")
#else
#define VANTAGE_IVDEP
#endif

// The iteration and gap kernels are compiled three times, for x86-64-v4 (AVX-512: 32 vector
// registers and mask registers for the selects), x86-64-v3 (AVX2: 8 floats a vector) and the
// baseline x86-64 (SSE2: 4), and the dynamic loader picks the clone the CPU runs (GCC function
// multiversioning), so one binary runs everywhere. The build keeps ISO floating point (no FMA
// contraction, no reassociation), the kernels are elementwise and their sums run over a fixed
// number of lanes, so all clones give bit-identical results. Defining
// VANTAGE_NO_SIMD_CLONES builds the baseline only, as ThreadSanitizer builds do: GCC 12's TSan
// instruments the clones' resolver, which the loader runs before TSan is set up (a segfault).
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__linux__) && \
    !defined(VANTAGE_NO_SIMD_CLONES) && !defined(__SANITIZE_THREAD__)
#define VANTAGE_SIMD_CLONES \
    __attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
#else
#define VANTAGE_SIMD_CLONES
#endif

namespace vantage {

using dibr_internal::Band;
using dibr_internal::BandComponent;
using dibr_internal::BandInputs;

std::string ToString(TvStepRule rule) {
    return rule == TvStepRule::kPreconditioned ? "preconditioned" : "scalar";
}
std::string ToString(TvWarmStart warm_start) {
    switch (warm_start) {
        case TvWarmStart::kPushPull:
            return "push-pull";
        case TvWarmStart::kMean:
            return "mean";
        case TvWarmStart::kInput:
            return "input";
        default:
            return "coarse-to-fine";
    }
}

void TvInpaintOptions::Validate() const {
    VANTAGE_CHECK_ARG(std::isfinite(huber_alpha) && huber_alpha >= 0.f,
                      "TvInpaintOptions::huber_alpha = " << huber_alpha);
    VANTAGE_CHECK_ARG(std::isfinite(lambda) && lambda >= 0.f,
                      "TvInpaintOptions::lambda = " << lambda);
    VANTAGE_CHECK_ARG(data_ring_px >= 1 && data_ring_px <= 64,
                      "TvInpaintOptions::data_ring_px = " << data_ring_px);
    VANTAGE_CHECK_ARG(std::isfinite(tau) && tau > 0.f, "TvInpaintOptions::tau = " << tau);
    VANTAGE_CHECK_ARG(std::isfinite(sigma) && sigma > 0.f, "TvInpaintOptions::sigma = " << sigma);
    VANTAGE_CHECK_ARG(tau * sigma * 8.f < 1.f, "TvInpaintOptions: tau * sigma * L^2 = "
                                                   << tau * sigma * 8.f
                                                   << " with L^2 = 8, need < 1 (unstable)");
    VANTAGE_CHECK_ARG(std::isfinite(step_scale) && step_scale >= 0.f,
                      "TvInpaintOptions::step_scale = " << step_scale);
    VANTAGE_CHECK_ARG(relaxation > 0.f && relaxation < 2.f,
                      "TvInpaintOptions::relaxation = " << relaxation << ", need (0, 2)");
    VANTAGE_CHECK_ARG(max_iterations > 0, "TvInpaintOptions::max_iterations = " << max_iterations);
    VANTAGE_CHECK_ARG(std::isfinite(gap_tolerance) && gap_tolerance >= 0.f,
                      "TvInpaintOptions::gap_tolerance = " << gap_tolerance);
    VANTAGE_CHECK_ARG(std::isfinite(change_tolerance) && change_tolerance >= 0.f,
                      "TvInpaintOptions::change_tolerance = " << change_tolerance);
    VANTAGE_CHECK_ARG(check_every > 0, "TvInpaintOptions::check_every = " << check_every);
    VANTAGE_CHECK_ARG(std::isfinite(auto_step_factor) && auto_step_factor > 0.f,
                      "TvInpaintOptions::auto_step_factor = " << auto_step_factor);
    VANTAGE_CHECK_ARG(std::isfinite(step_adapt_ratio) && step_adapt_ratio >= 0.f,
                      "TvInpaintOptions::step_adapt_ratio = " << step_adapt_ratio);
    VANTAGE_CHECK_ARG(
        std::isfinite(step_adapt_max_growth) && step_adapt_max_growth >= 1.f,
        "TvInpaintOptions::step_adapt_max_growth = " << step_adapt_max_growth << ", need >= 1");
    VANTAGE_CHECK_ARG(std::isfinite(step_adapt_min_gap) && step_adapt_min_gap >= 0.f,
                      "TvInpaintOptions::step_adapt_min_gap = " << step_adapt_min_gap);
    VANTAGE_CHECK_ARG(hot_row_iterations >= 0,
                      "TvInpaintOptions::hot_row_iterations = " << hot_row_iterations);
    VANTAGE_CHECK_ARG(std::isfinite(dual_repair_trigger) && dual_repair_trigger >= 0.f,
                      "TvInpaintOptions::dual_repair_trigger = " << dual_repair_trigger);
    VANTAGE_CHECK_ARG(batch_variables > 0,
                      "TvInpaintOptions::batch_variables = " << batch_variables);
    VANTAGE_CHECK_ARG(parallel_min_pixels > 0,
                      "TvInpaintOptions::parallel_min_pixels = " << parallel_min_pixels);
    VANTAGE_CHECK_ARG(coarse_min_variables > 0,
                      "TvInpaintOptions::coarse_min_variables = " << coarse_min_variables);
    VANTAGE_CHECK_ARG(coarse_min_size_px >= 2,
                      "TvInpaintOptions::coarse_min_size_px = " << coarse_min_size_px);
}

namespace {

// Per-component outcome, aggregated in component order.
struct ComponentStats {
    int iterations = 0;
    double energy = 0, gap = 0;
    bool converged = false;
    int exact = 0;  // components solved without iterating
    float step_growth = 1.f;  // largest growth of a component's step ratio (adaptive steps)
    std::int64_t variables = 0, iterated_variables = 0, stored = 0;
    bool primal_certified = false;  // its last stopping test met the tolerance at the dual the
                                    // primal iterate defines (BandSolver::PrimalIterateDual)
    int hot_passes = 0;             // local refinements (BandSolver::RefineHotRows)
    std::int64_t hot_pixel_iterations = 0;  // their iterations x variables
};

// The state of one batch's solve between stopping tests.
struct BatchRun {
    ComponentStats st;
    std::vector<int> chunks;  // row chunks of the parallel sweep
    bool parallel = false;    // the band runs its loops in parallel
    bool active = false;      // still iterating
    int block = 1;            // iterations per fork and join of the parallel sweep
    dibr_internal::DualRepair repair;  // the second certificate's graph and dual
    int repair_skips = 0;              // stopping tests to pass before the next repair
    // The repair's graph built beside the iterations (see BandSolver::StartPreparing).
    std::unique_ptr<tbb::task_group> preparing;
    bool preparing_graph = false;
    // Per component at the last stopping test: the gap's node terms, box terms and energy
    // at the iterate's own dual (what the adaptive steps compare).
    std::vector<double> comp_nodes, comp_box, comp_energy;
    // Per band row: nodes and pixels its spans iterate (set at Start), and the scratch of
    // RefineHotRows.
    std::vector<int> row_work;
    // The dual the primal iterate defines (BandSolver::PrimalIterateDual): 0 outside the dual
    // spans once set up (cert_ready), for the whole solve.
    std::vector<float> cert_px, cert_py;
    bool cert_ready = false;
    bool primal_certificate = true;  // still taken (see Advance)
    std::vector<double> row_gap;
    bool row_gap_taken = false;  // row_gap holds this test's (TakeRowGaps)
    std::vector<int> row_order;
    std::vector<std::uint8_t> row_hot;
    std::vector<std::uint8_t> last_hot;  // the rows of the last refinement (empty: none yet)
    std::vector<std::pair<int, int>> hot_ranges;
};

// Iterations a band's row chunks run between two joins (at most; see IterateBlock).
constexpr int kBlockIterations = 10;

// A parallel band's sweep has a chunk of rows per thread, and more when the band is large: a
// chunk iterates a block on its own, so chunks of at most about kSweepChunkPixels stored pixels
// (all the step's arrays about 0.6 MB) stay in a core's cache for the block. Built-in 640x480
// (66 000 stored pixels: 6 chunks instead of 2), old and new binaries alternated, three rounds:
// 1 thread 22.4 -> 21.4 ms (view 0) and 21.1 -> 20.2 ms (view 1); 2 threads unchanged within
// 1%, `vantage bench dibr` unchanged: TBB then handed each chunk to whichever thread came first,
// so its arrays left the cache they were kept in (IterateBlock now keeps a chunk on its thread).
// 320x180 (21 000) keeps its 2 chunks: 6 were 5% slower there on 2 threads. Chunks do not
// change the result (IterateBlock). Their number is a multiple of the threads (see Start).
constexpr int kSweepChunkPixels = 12288;

// Most a component's step ratio grows at one stopping test, and the least growth worth a pass
// over its steps (see BandSolver::AdaptSteps). Smaller growths skipped: the same iteration
// counts on the `bench restore` cases within 10%, and 320x180 view 0 0.07 ms faster on 2 threads
// (each pass also moves the steps' cache lines to the thread that writes them).
constexpr double kMaxStepGrowthPerTest = 2.0;
constexpr float kMinStepGrowth = 1.5f;

// Local refinement (TvInpaintOptions::hot_row_iterations): a stopping test whose gap is within
// kHotRowTrigger times the tolerance refines the rows that hold kHotRowShare of the gap's terms,
// kHotRowMargin rows around each, if they are at most kHotRowMaxWork of the band's work. On the
// built-in `bench restore` cases the gap's terms late in a solve sit in a few dozen rows (640x480
// view 1 at iteration 240: 87% in 12 of about 1 100 row spans, rows 244-264, a cut along a weak
// colour edge). A trigger of 10 took 640x480 view 1 to 280 iterations, 30 to 220 (100 as 30);
// a share of 0.5 or 0.7 refined sooner and more often for no fewer iterations; refining only
// when the gap fell less than 1.5x or 2x since the last test lost 20 iterations at 320x180.
constexpr double kHotRowTrigger = 30.0;
constexpr double kHotRowShare = 0.9;
constexpr int kHotRowMargin = 4;
constexpr double kHotRowMaxWork = 0.35;
constexpr int kHotRowMinSplitRows = 4 * kBlockIterations;

// A refinement whose rows all lie within the last refinement's runs kHotRowRepeatFactor times
// hot_row_iterations: the gap came back to rows already refined, which converge slowly. Built-in
// 640x480 view 1 refined rows 242-279 (with three other runs) at iteration 160, then 242-270 at
// 180 and again at 200: the repaired gap went 1.61 -> 1.13 in the pass at 180, 1.13 -> 1.01 in
// the band's 20 iterations after it, 1.01 -> 0.59 in the pass at 200 (times the tolerance), so
// the band iterated 40 times for what its rows held. With 200 iterations at 180 it met the gap at
// 200 instead of 220 (2 threads, medians of five alternated rounds, 12.92 -> 12.18 ms); 3x met
// it at 200 too. No other `bench restore` case refines rows again before it stops; on real holes
// (`vantage restore DATASET --max-iterations 5000`, all frames) 7-Scenes redkitchen's 300 frames
// repeat 22 passes, 91 140 -> 91 160 iterations, SUN3D studyroom's 50 frames 19 680 -> 19 640,
// ICL-NUIM's 5 3 700 -> 3 680, their times within the noise (1 876 -> 1 870 ms, 528 -> 516 ms,
// 120 -> 123 ms in all).
constexpr int kHotRowRepeatFactor = 2;

// The third certificate (the dual the primal iterate defines, repaired) is taken first at each
// test that repairs, until it comes out above kPrimalCertificateGiveUp times the repaired one.
// On image-spanning bands late in a solve it is within 0.2-1.5x the repaired one (built-in
// 640x480 view 0 at iteration 280: 0.67 against 3.1 times the tolerance, which saves a stopping
// interval; view 1 1.2x at its first, and giving up only at 4x took it at each later test there,
// to no use); on batches of small components it stayed 10 to 2 000 times above it. Taken first,
// one that meets the tolerance spares the repair of the iterate's dual and its gap (built-in
// 640x480 view 0 stops so at iteration 280: 12.34 -> 11.89 ms on 2 threads, against taking it
// after the repaired gap where that was within 4 times the tolerance; dibr/README.md).
constexpr double kPrimalCertificateGiveUp = 1.0;

// Most stopping tests a batch passes without a repair of its dual after one that missed the
// tolerance (see BandSolver::Advance).
constexpr int kMaxRepairSkips = 3;

// A test whose gap is within this factor of the repair's trigger starts building the repair's
// graph beside the iterations that follow (built-in 320x180: the graph costs about 40 ns a free
// variable, 0.35 ms, which the other thread spent waiting when it was built at the trigger). A
// graph built for a solve that stops before the trigger is wasted: 30 times the trigger cost
// the capped solves of `vantage bench dibr` at 640x480 6%, whose gaps level off at 25 to 60
// times the tolerance.
constexpr double kEarlyRepairGraph = 3.0;

// Huber norm h_alpha(r) of a gradient magnitude r >= 0 (thesis eq. 3.18; alpha = 0: r).
inline double Huber(double r, double alpha) {
    if (alpha <= 0) return r;
    return r <= alpha ? r * r / (2 * alpha) : r - alpha / 2;
}

// Spans per chunk of the gap kernels' parallel loops at least. A gap is a few vectors per
// span; chunks of 16 spans made a test cost about five iterations at 320x180. To the 1e-3 gap,
// 2 threads, three rounds of the solver alone: 320x180 view 0 3.44 / 3.40 / 3.40 ms with 16,
// 3.31 / 3.54 / 3.29 with 128, 3.36 / 3.36 / 3.32 with 64, 3.25 / 3.31 / 3.31 with 512; 640x480
// view 0 19.9 / 20.0 / 19.7 ms with 16, 19.5 / 19.6 / 19.3 with 128; serial loops 3.50 and
// 21.3 ms.
constexpr int kGapSpansPerChunk = 128;

// Calls f(j0, j1) on consecutive ranges of the n spans: in parallel chunks, or once for all.
// The kernels loop over their range themselves, so a span costs no call of its own.
template <typename F>
void ForSpans(int n, bool parallel, F&& f) {
    if (parallel) {
        tbb::parallel_for(tbb::blocked_range<int>(0, n, kGapSpansPerChunk),
                          [&](const tbb::blocked_range<int>& r) { f(r.begin(), r.end()); });
    } else if (n > 0) {
        f(0, n);
    }
}

// Lanes of the gap kernels' partial sums: one AVX2 vector, two SSE2 vectors.
using dibr_internal::kLanes;
inline float SumLanes(const float (&v)[kLanes]) {
    return ((v[0] + v[4]) + (v[1] + v[5])) + ((v[2] + v[6]) + (v[3] + v[7]));
}

// Calls terms(i, k) for i in [i0, i1), k the lane whose partial sum i adds to: whole vectors
// of kLanes first (each lane its own sum, so the loop vectorizes), then the rest in lane 0.
template <typename F>
__attribute__((always_inline)) inline void ForLanes(int i0, int i1, F&& terms) {
    int i = i0;
    for (; i + kLanes <= i1; i += kLanes) {
        for (int k = 0; k < kLanes; ++k) terms(i + k, k);
    }
    for (; i < i1; ++i) terms(i, 0);
}

// The chunks [0, n) of a block split into consecutive home runs of w workers: Take(k) gives
// worker k the next chunk of its own run, and once that is empty the last chunk of the run with
// the most left (-1 when none is left). Thread-safe.
class ChunkRuns {
   public:
    ChunkRuns(int n, int w) : next_(w), end_(w) {
        for (int k = 0; k < w; ++k) {
            next_[k] = static_cast<int>(std::int64_t{n} * k / w);
            end_[k] = static_cast<int>(std::int64_t{n} * (k + 1) / w);
        }
    }
    int Take(int k) {
        std::lock_guard<std::mutex> lock(mutex_);
        if (next_[k] < end_[k]) return next_[k]++;
        int most = -1;
        for (int j = 0; j < static_cast<int>(next_.size()); ++j) {
            if (end_[j] > next_[j] && (most < 0 || end_[j] - next_[j] > end_[most] - next_[most]))
                most = j;
        }
        return most < 0 ? -1 : --end_[most];
    }

   private:
    std::mutex mutex_;
    std::vector<int> next_, end_;
};

// Calls f(c) once for every chunk c of [0, n), in one parallel loop of a worker per thread
// (at most n), each taking its chunks from ChunkRuns.
template <typename F>
void ForHomeRuns(int n, F&& f) {
    const int nw = std::min(n, std::max(1, tbb::this_task_arena::max_concurrency()));
    ChunkRuns runs(n, nw);
    tbb::parallel_for(tbb::blocked_range<int>(0, nw, 1), [&](const tbb::blocked_range<int>& r) {
        for (int w = r.begin(); w != r.end(); ++w) {
            for (int c; (c = runs.Take(w)) >= 0;) f(c);
        }
    });
}

// Calls f(j) once for every j of [0, n), in one parallel loop of a worker per thread (at most
// n), each taking the lowest j not yet taken.
template <typename F>
void ForInOrder(int n, F&& f) {
    const int nw = std::min(n, std::max(1, tbb::this_task_arena::max_concurrency()));
    std::atomic<int> next{0};
    tbb::parallel_for(tbb::blocked_range<int>(0, nw, 1), [&](const tbb::blocked_range<int>& r) {
        for (int w = r.begin(); w != r.end(); ++w) {
            for (int j; (j = next.fetch_add(1, std::memory_order_relaxed)) < n;) f(j);
        }
    });
}

// Chambolle-Pock 2011, Alg. 1 (theta = 1), over-relaxed (Condat 2013, Alg. 3.1), on one band,
// C coupled channels: u~ = prox_G(u + tau div p), p~ = prox_F*(p + sigma grad(2 u~ - u)), then
// (u, p) += rho ((u~, p~) - (u, p)). An iteration runs the dual half of one such step and the
// primal half of the next (ubar = 2 u~ - u carries the extrapolation between them), so its
// first iteration from p = 0 is exactly the plain algorithm's. kDir: directional weights (the
// dual's feasible set is the ellipse p_x^2 ix + p_y^2 iy <= 1 at each node, band.h).
template <int C, bool kDir>
struct BandSolver {
    Band& b;
    const std::size_t n;
    const float rho_;  // over-relaxation
    BandSolver(Band& band, float rho)
        : b(band), n(static_cast<std::size_t>(band.size)), rho_(rho) {}

    // p~ <- proj_{|p| <= g}((p + sigma grad ubar) * shrink), the weighted Huber prox of F*, on
    // dual spans [j0, j1); p <- p + rho (p~ - p) (kRelax) or p~. Inlined into the SIMD clones
    // that call it. Directional: the projection onto the node's ellipse, a scaling of p as the
    // ball's is (it is the unit ball of q = (p_x / g_x, p_y / g_y), whose step is one per node).
    template <bool kRelax>
    __attribute__((always_inline)) inline void DualBody(int j0, int j1) {
        float* __restrict px[C];
        float* __restrict py[C];
        const float* __restrict ub[C];
        for (int c = 0; c < C; ++c) {
            px[c] = b.px.data() + c * n;
            py[c] = b.py.data() + c * n;
            ub[c] = b.ubar.data() + c * n;
        }
        const float* __restrict sx = b.sx.data();
        const float* __restrict sy = b.sy.data();
        const float* __restrict sh = b.shrink.data();
        const float* __restrict rad = b.radius.data();
        const float* __restrict ix = kDir ? b.ix.data() : nullptr;
        const float* __restrict iy = kDir ? b.iy.data() : nullptr;
        const float rho = rho_;
        for (int j = j0; j < j1; ++j) {
            const dibr_internal::DualSpan sp = b.dual[j];
            const int down = sp.down;
            // The arrays never alias (distinct channels and variables); tell the vectorizer so.
            VANTAGE_IVDEP
            for (int i = sp.i0; i < sp.i1; ++i) {
                float qx[C], qy[C];
                float n2 = 0.f;
                for (int c = 0; c < C; ++c) {
                    qx[c] = (px[c][i] + sx[i] * (ub[c][i + 1] - ub[c][i])) * sh[i];
                    qy[c] = (py[c][i] + sy[i] * (ub[c][i + down] - ub[c][i])) * sh[i];
                    if constexpr (kDir) {
                        n2 += qx[c] * qx[c] * ix[i] + qy[c] * qy[c] * iy[i];
                    } else {
                        n2 += qx[c] * qx[c] + qy[c] * qy[c];
                    }
                }
                float s;
                if constexpr (kDir) {
                    s = 1.f / std::max(1.f, std::sqrt(n2));  // no radius to read
                } else {
                    const float g = rad[i];
                    s = g / std::max(std::max(g, std::sqrt(n2)), std::numeric_limits<float>::min());
                }
                for (int c = 0; c < C; ++c) {
                    if constexpr (kRelax) {
                        px[c][i] += rho * (qx[c] * s - px[c][i]);
                        py[c][i] += rho * (qy[c] * s - py[c][i]);
                    } else {
                        px[c][i] = qx[c] * s;
                        py[c][i] = qy[c] * s;
                    }
                }
            }
        }
    }

    // u~ <- clamp(prox_G(u + tau div p)) on the box, ubar <- 2 u~ - u, u <- u + rho (u~ - u)
    // (kRelax) or u~, on primal spans [j0, j1). A span may hold fixed pixels between its
    // variables: their tau is 0, so they keep u (and ubar = u) exactly and never pass through
    // the clamp. Writes max |u~ - u| per span to span_change when kChange.
    template <bool kData, bool kChange, bool kRelax>
    __attribute__((always_inline)) inline void PrimalBody(int j0, int j1) {
        const float* __restrict tau = b.tau.data();
        const float* __restrict c1 = kData ? b.c1.data() : nullptr;
        const float rho = rho_;
        for (int j = j0; j < j1; ++j) {
            const dibr_internal::PrimalSpan sp = b.primal[j];
            const dibr_internal::BandComponent& comp = b.components[sp.component];
            const int up = sp.up;
            float change = 0.f;
            for (int c = 0; c < C; ++c) {
                const float* __restrict px = b.px.data() + c * n;
                const float* __restrict py = b.py.data() + c * n;
                float* __restrict u = b.u.data() + c * n;
                float* __restrict ub = b.ubar.data() + c * n;
                const float* __restrict c2 = kData ? b.c2.data() + c * n : nullptr;
                const float lo = comp.lo[c], hi = comp.hi[c];
                VANTAGE_IVDEP
                for (int i = sp.i0; i < sp.i1; ++i) {
                    const float div = px[i] - px[i - 1] + py[i] - py[i + up];
                    float v = u[i] + tau[i] * div;
                    if constexpr (kData) v = v * c1[i] + c2[i];
                    v = tau[i] > 0.f ? std::min(std::max(v, lo), hi) : u[i];
                    if constexpr (kChange) change = std::max(change, std::abs(v - u[i]));
                    ub[i] = 2.f * v - u[i];
                    if constexpr (kRelax) {
                        u[i] += rho * (v - u[i]);
                    } else {
                        u[i] = v;
                    }
                }
            }
            if constexpr (kChange) b.span_change[j] = change;
        }
    }

    template <bool kRelax>
    __attribute__((noinline)) VANTAGE_SIMD_CLONES void DualSpans(int j0, int j1) {
        DualBody<kRelax>(j0, j1);
    }
    template <bool kData, bool kChange, bool kRelax>
    __attribute__((noinline)) VANTAGE_SIMD_CLONES void PrimalSpans(int j0, int j1) {
        PrimalBody<kData, kChange, kRelax>(j0, j1);
    }

    // One iteration over rows [k0, k1): the dual steps of their nodes, then the primal steps of
    // their variables (whose divergence reads the duals of a row and of the one above).
    template <bool kData, bool kChange, bool kRelaxD, bool kRelaxP>
    __attribute__((noinline)) VANTAGE_SIMD_CLONES void SweepRows(int k0, int k1) {
        if (k0 >= k1) return;
        DualBody<kRelaxD>(b.row_dual[k0], b.row_dual[k1]);
        PrimalBody<kData, kChange, kRelaxP>(b.row_primal[k0], b.row_primal[k1]);
    }

    // The kind of one iteration: its dual and its primal half each relaxed or plain, and
    // whether it records the change (only when both are plain).
    struct Kind {
        bool relax_dual = false, relax_primal = false, change = false;
    };

    // One iteration of kind k over dual rows [d0, d1) and primal rows [p0, p1) (empty ranges
    // allowed): the dual steps first, then the primal steps.
    template <bool kData>
    void Rows(Kind k, int d0, int d1, int p0, int p1) {
        const int* rd = b.row_dual.data();
        const int* rp = b.row_primal.data();
        if (d0 < d1) {
            if (k.relax_dual) {
                DualSpans<true>(rd[d0], rd[d1]);
            } else {
                DualSpans<false>(rd[d0], rd[d1]);
            }
        }
        if (p0 >= p1) return;
        if (k.relax_primal) {
            PrimalSpans<kData, false, true>(rp[p0], rp[p1]);
        } else if (k.change) {
            PrimalSpans<kData, true, false>(rp[p0], rp[p1]);
        } else {
            PrimalSpans<kData, false, false>(rp[p0], rp[p1]);
        }
    }

    // One iteration of kind k over all rows in one call (dual and primal steps fused).
    template <bool kData>
    void AllRows(Kind k) {
        const int nr = static_cast<int>(b.rows.size());
        if (k.relax_dual && k.relax_primal) {
            SweepRows<kData, false, true, true>(0, nr);
        } else if (k.relax_dual) {
            SweepRows<kData, false, true, false>(0, nr);
        } else if (k.relax_primal) {
            SweepRows<kData, false, false, true>(0, nr);
        } else if (k.change) {
            SweepRows<kData, true, false, false>(0, nr);
        } else {
            SweepRows<kData, false, false, false>(0, nr);
        }
    }

    // Iterations of kinds[0, count) over rows [chunks.front(), chunks.back()) (all rows, but for
    // a local refinement), split into the row chunks, with one fork and join for all of them (a
    // fork and join costs about as much as an iteration of a 320x180 band). Row k's dual step
    // reads ubar of rows k and k + 1 of the iteration before; its primal step reads the duals
    // of rows k - 1 and k of the same iteration. So a chunk can run `count` iterations on its
    // own over a region that loses a row at each inner edge per iteration (a trapezoid: at
    // iteration t, rows [a + t, e - t + 1) for the primal, one row more above for the dual),
    // reading and writing no row another chunk writes meanwhile. What is left, a triangle
    // around each seam s (at iteration t, dual rows [s - t + 1, s + t - 1) and primal rows
    // [s - t + 1, s + t)), follows once the chunks on both sides are done, on the thread that
    // finishes the second of them; the triangles of different seams are disjoint and read no
    // row a chunk writes. Every step of every row is taken once, with the values of the
    // sequential sweep: the result does not depend on the split, nor on which thread takes
    // what. Requires count <= the smallest chunk's rows / 2.
    //
    // Each thread has a home run of consecutive chunks, taken in order, and then takes the
    // last chunks of the run with the most left, so the same thread sweeps the same rows from
    // block to block (they stay in its core's cache) while a late or slow thread still has its
    // share taken over. TBB's own split gave the chunks to whichever thread came first, so a
    // chunk's arrays moved between the cores' caches: 17% of the threads' time in a block was
    // idle at 640x480. Built-in cases on 2 threads, medians of five rounds with the old binary
    // alternated (`vantage bench restore --only builtin --runs 9`, a busy machine): 640x480
    // view 0 13.72 -> 12.65 ms, view 1 14.22 -> 13.47 ms (the chunk count rounded to a
    // multiple of the threads alone, see Start: 13.70 and 13.95 ms); 320x180 (2 chunks)
    // unchanged. An iteration of the image-spanning band of 640x480 view 0, in blocks with
    // nothing else running beside them: 24 -> 22.6 us (one thread: 42 us).
    template <bool kData>
    void IterateBlock(const std::vector<int>& chunks, const Kind* kinds, int count) {
        const int nc = static_cast<int>(chunks.size()) - 1;
        if (nc <= 1) {
            const int k0 = chunks.front(), k1 = chunks.back();
            if (k0 == 0 && k1 == static_cast<int>(b.rows.size())) {
                for (int t = 0; t < count; ++t) AllRows<kData>(kinds[t]);
            } else {
                for (int t = 0; t < count; ++t) Rows<kData>(kinds[t], k0, k1, k0, k1);
            }
            return;
        }
        const auto chunk = [&](int c) {
            const int a = chunks[c], e = chunks[c + 1];
            for (int t = 1; t <= count; ++t) {
                const int end = c + 1 < nc ? e - t + 1 : e;
                Rows<kData>(kinds[t - 1], c > 0 ? a + t - 1 : a, end, c > 0 ? a + t : a, end);
            }
        };
        const auto seam = [&](int c) {
            const int s = chunks[c + 1];
            for (int t = 1; t <= count; ++t)
                Rows<kData>(kinds[t - 1], s - t + 1, s + t - 1, s - t + 1, s + t);
        };
        // Per seam: the chunks beside it still running (2, 1, 0).
        std::vector<std::atomic<int>> beside(static_cast<std::size_t>(nc - 1));
        for (auto& n : beside) n.store(2, std::memory_order_relaxed);
        const auto done = [&](int s) {  // a chunk beside seam s is done
            if (beside[s].fetch_sub(1, std::memory_order_acq_rel) == 1) seam(s);
        };
        ForHomeRuns(nc, [&](int c) {
            chunk(c);
            if (c > 0) done(c - 1);
            if (c + 1 < nc) done(c);
        });
    }

    // Per row: the nodes and pixels its spans iterate.
    std::vector<int> RowWork() const {
        const int nr = static_cast<int>(b.rows.size());
        std::vector<int> work(nr, 0);
        for (int k = 0; k < nr; ++k) {
            int w = 0;
            for (int j = b.row_dual[k]; j < b.row_dual[k + 1]; ++j)
                w += b.dual[j].i1 - b.dual[j].i0;
            for (int j = b.row_primal[k]; j < b.row_primal[k + 1]; ++j) {
                w += b.primal[j].i1 - b.primal[j].i0;
            }
            work[k] = w;
        }
        return work;
    }

    // Row boundaries of up to `parts` chunks of rows [k0, k1) of about equal work, each at least
    // two rows: {k0, ..., k1}.
    static std::vector<int> Chunks(const std::vector<int>& work, int k0, int k1, int parts) {
        std::vector<std::int64_t> cum(static_cast<std::size_t>(k1 - k0) + 1, 0);
        for (int k = k0; k < k1; ++k) cum[k - k0 + 1] = cum[k - k0] + work[k];
        std::vector<int> chunks = {k0};
        for (int c = 1; c < parts; ++c) {
            const std::int64_t target = cum.back() * c / parts;
            const int k = k0 + static_cast<int>(std::lower_bound(cum.begin(), cum.end(), target) -
                                                cum.begin());
            if (k - chunks.back() >= 2 && k1 - k >= 2) chunks.push_back(k);
        }
        chunks.push_back(k1);
        return chunks;
    }

    // The iterations per fork and join that row chunks allow (see IterateBlock).
    static int BlockFor(const std::vector<int>& chunks) {
        int block = kBlockIterations;
        for (std::size_t c = 0; c + 1 < chunks.size(); ++c)
            block = std::min(block, (chunks[c + 1] - chunks[c]) / 2);
        return std::max(block, 1);
    }

    // The channel planes of u and of a dual (PX, PY: channel c at c * n).
    template <typename P>
    __attribute__((always_inline)) inline void Planes(P* PX,
                                                      P* PY,
                                                      const float* __restrict (&uu)[C],
                                                      P* __restrict (&px)[C],
                                                      P* __restrict (&py)[C]) const {
        for (int c = 0; c < C; ++c) {
            uu[c] = b.u.data() + c * n;
            px[c] = PX + c * n;
            py[c] = PY + c * n;
        }
    }

    // The dual the primal iterate defines: at each active node the maximiser of
    // <grad u, p> - F*(p), p = g z / max(alpha, |z|) with z = grad u (the edges that exist),
    // whose node terms in the gap are 0 (directional: p~ = g z~ / max(alpha, |z~|) with
    // z~ = (g_x z_x, g_y z_y) / g, and p = (p~_x g_x, p~_y g_y) / g). Feasible (|p| <= g, the
    // ellipse) up to rounding.
    __attribute__((noinline)) VANTAGE_SIMD_CLONES void IterateDualSpans(
        int j0, int j1, float alpha, float* PX, float* PY) const {
        const float* __restrict rad = b.radius.data();
        const float* __restrict wx = kDir ? b.wx.data() : nullptr;
        const float* __restrict wy = kDir ? b.wy.data() : nullptr;
        const float* __restrict sx = b.sx.data();
        const float* __restrict sy = b.sy.data();
        const float* __restrict uu[C];
        float* __restrict px[C];
        float* __restrict py[C];
        Planes(PX, PY, uu, px, py);
        for (int j = j0; j < j1; ++j) {
            const dibr_internal::DualSpan sp = b.dual[j];
            const int down = sp.down;
            VANTAGE_IVDEP
            for (int i = sp.i0; i < sp.i1; ++i) {
                const float g = rad[i];
                const bool ex = sx[i] > 0.f, ey = sy[i] > 0.f;
                float ax = ex ? 1.f : 0.f, ay = ey ? 1.f : 0.f;  // g_x / g, g_y / g
                if constexpr (kDir) {
                    const float inv_g = 1.f / std::max(g, std::numeric_limits<float>::min());
                    ax *= wx[i] * inv_g;
                    ay *= wy[i] * inv_g;
                }
                float zx[C], zy[C];
                float z2 = 0.f;
                for (int c = 0; c < C; ++c) {
                    zx[c] = (uu[c][i + 1] - uu[c][i]) * ax;
                    zy[c] = (uu[c][i + down] - uu[c][i]) * ay;
                    z2 += zx[c] * zx[c] + zy[c] * zy[c];
                }
                const float s =
                    g / std::max(std::max(alpha, std::sqrt(z2)), std::numeric_limits<float>::min());
                for (int c = 0; c < C; ++c) {
                    px[c][i] = zx[c] * s * ax;
                    py[c][i] = zy[c] * s * ay;
                }
            }
        }
    }
    void PrimalIterateDual(float alpha, BatchRun* run) const {
        if (!run->cert_ready) {  // nodes outside the spans hold 0 for the whole solve
            run->cert_px.assign(b.px.size(), 0.f);
            run->cert_py.assign(b.py.size(), 0.f);
            run->cert_ready = true;
        }
        float* px = run->cert_px.data();
        float* py = run->cert_py.data();
        ForSpans(static_cast<int>(b.dual.size()), run->parallel,
                 [&](int j0, int j1) { IterateDualSpans(j0, j1, alpha, px, py); });
    }

    // Fenchel-Young terms of F at the nodes of dual spans [j0, j1): F(z) = g h_alpha(|z|),
    // F*(p) = alpha |p|^2 / (2 g) on |p| <= g. Branch-free float terms (each >= 0 up to
    // rounding) summed per span, spans summed in double: it vectorizes like the iteration.
    // Inactive nodes inside a span have g = 0 and p = 0: their terms are 0. Directional (g the
    // larger of g_x, g_y): F(z) = h_{g alpha}(|(g_x z_x, g_y z_y)|) = g h_alpha(|z~|) with
    // z~ = (g_x z_x, g_y z_y) / g, F*(p) = alpha |p~|^2 / (2 g) on |p~| <= g with
    // p~^2 = g^2 (p_x^2 ix + p_y^2 iy): the same terms with z~ and p~.
    __attribute__((noinline)) VANTAGE_SIMD_CLONES void DualGaps(
        int j0, int j1, float alpha, const float* PX, const float* PY) {
        const float* __restrict uu[C];
        const float* __restrict px[C];
        const float* __restrict py[C];
        Planes(PX, PY, uu, px, py);
        const float* __restrict sx = b.sx.data();
        const float* __restrict sy = b.sy.data();
        const float* __restrict rad = b.radius.data();
        const float* __restrict ix = kDir ? b.ix.data() : nullptr;
        const float* __restrict iy = kDir ? b.iy.data() : nullptr;
        const float inv_2a = alpha > 0.f ? 0.5f / alpha : 0.f;
        const float half_a = 0.5f * alpha;
        for (int j = j0; j < j1; ++j) {
            const dibr_internal::DualSpan sp = b.dual[j];
            const int down = sp.down;
            // Loads are unconditional (every node's right and lower neighbours are stored) and
            // choices are selects, so the loop vectorizes; kLanes partial sums, one per lane,
            // keep the sum's order fixed whatever the vector width.
            float energy[kLanes] = {}, gap[kLanes] = {};
            const auto terms = [&](int i, int k) {
                const float g = rad[i];
                // sx, sy > 0 exactly where the difference exists at an active node with g > 0.
                const bool ex = sx[i] > 0.f, ey = sy[i] > 0.f;
                // Directional: (g_x / g)^2 = 1 / (g^2 ix) where the x difference exists (there
                // g, g_x > 0, so ix > 0), and alike for y.
                float wx2 = 1.f, wy2 = 1.f;
                if constexpr (kDir) {
                    wx2 = ex ? 1.f / (g * g * ix[i]) : 0.f;
                    wy2 = ey ? 1.f / (g * g * iy[i]) : 0.f;
                }
                float z2 = 0.f, zp = 0.f, pp = 0.f;
                for (int c = 0; c < C; ++c) {
                    const float dx = uu[c][i + 1] - uu[c][i], dy = uu[c][i + down] - uu[c][i];
                    const float zx = ex ? dx : 0.f;
                    const float zy = ey ? dy : 0.f;
                    zp += zx * px[c][i] + zy * py[c][i];
                    if constexpr (kDir) {
                        z2 += zx * zx * wx2 + zy * zy * wy2;
                        pp += (px[c][i] * px[c][i] * ix[i] + py[c][i] * py[c][i] * iy[i]) * g * g;
                    } else {
                        z2 += zx * zx + zy * zy;
                        pp += px[c][i] * px[c][i] + py[c][i] * py[c][i];
                    }
                }
                const float r = std::sqrt(z2);
                const float m = std::min(r, alpha);
                const float h = g * (m * m * inv_2a + r - m);  // g h_alpha(r), branch-free
                const float q = half_a * pp / std::max(g, std::numeric_limits<float>::min());
                const float fs = g > 0.f ? q : 0.f;
                energy[k] += h;
                gap[k] += h + fs - zp;
            };
            ForLanes(sp.i0, sp.i1, terms);
            b.dual_energy[j] = SumLanes(energy);
            b.dual_gap[j] = SumLanes(gap);
        }
    }

    // Fenchel-Young terms of G at the variables of primal spans [j0, j1), w = div p; the
    // fixed pixels inside a span (tau = 0) add nothing.
    template <bool kData>
    __attribute__((noinline)) VANTAGE_SIMD_CLONES void PrimalGaps(int j0,
                                                                  int j1,
                                                                  const float* PX,
                                                                  const float* PY) {
        const float* __restrict lam = b.lambda.data();
        const float* __restrict tau = b.tau.data();
        for (int j = j0; j < j1; ++j) {
            const dibr_internal::PrimalSpan sp = b.primal[j];
            const dibr_internal::BandComponent& comp = b.components[sp.component];
            float energy[kLanes] = {}, gap[kLanes] = {};
            for (int c = 0; c < C; ++c) {
                const float* __restrict px = PX + c * n;
                const float* __restrict py = PY + c * n;
                const float* __restrict uu = b.u.data() + c * n;
                const float* __restrict ff = b.f.data() + c * n;
                const float lo = comp.lo[c], hi = comp.hi[c];
                const auto terms = [&](int i, int k) {
                    const float w = px[i] - px[i - 1] + py[i] - py[i + sp.up];
                    const float u = uu[i];
                    const bool var = tau[i] > 0.f;
                    // G = indicator of the box (the maximum principle): G*(w) = max(w lo, w hi).
                    const float bh = w * (hi - u), bl = w * (lo - u);
                    const float box = var ? (w > 0.f ? bh : bl) : 0.f;
                    if constexpr (kData) {
                        // G(u) = lam/2 (u - f)^2 on the box; G*(w) = its max over the box.
                        const float l = lam[i];
                        const float f = ff[i];
                        const float us = std::min(std::max(f + w / std::max(l, 1e-30f), lo), hi);
                        const float gs = w * us - 0.5f * l * (us - f) * (us - f);
                        const float gu = 0.5f * l * (u - f) * (u - f);
                        energy[k] += l > 0.f ? gu : 0.f;
                        gap[k] += l > 0.f ? gu + gs - u * w : box;
                    } else {
                        gap[k] += box;
                    }
                };
                ForLanes(sp.i0, sp.i1, terms);
            }
            b.primal_energy[j] = SumLanes(energy);
            b.primal_gap[j] = SumLanes(gap);
        }
    }

    // Energy of the band and the primal-dual gap P(u) - D(p), summed in span order. The gap is
    // a sum of Fenchel-Young terms of F at every node and of G at every variable, each >= 0,
    // so it bounds P(u) - min P from above, for any feasible p (|p| <= g).
    //
    // A parallel band with more than one row chunk takes the terms per chunk, each
    // thread from its home run of them as in IterateBlock, so that it reads the rows its own
    // sweep keeps in its cache, dual and primal terms in one loop; the terms and their sums do
    // not depend on the split. Against spans in chunks of kGapSpansPerChunk (two rounds of five
    // alternated, as in IterateBlock): 640x480 view 1 13.56 / 13.32 -> 12.97 / 12.95 ms, view 0
    // 12.49 / 12.39 -> 12.40 / 12.38 ms, 320x180 view 1 2.72 / 2.69 -> 2.62 / 2.62 ms.
    void GapAt(const BatchRun& run,
               bool data,
               float alpha,
               const float* PX,
               const float* PY,
               double* energy,
               double* gap) {
        const auto primal_gaps = [&](int j0, int j1) {
            if (data) {
                PrimalGaps<true>(j0, j1, PX, PY);
            } else {
                PrimalGaps<false>(j0, j1, PX, PY);
            }
        };
        const std::vector<int>& ch = run.chunks;
        if (run.parallel && ch.size() > 2) {
            ForHomeRuns(static_cast<int>(ch.size()) - 1, [&](int c) {
                DualGaps(b.row_dual[ch[c]], b.row_dual[ch[c + 1]], alpha, PX, PY);
                primal_gaps(b.row_primal[ch[c]], b.row_primal[ch[c + 1]]);
            });
        } else {
            ForSpans(static_cast<int>(b.dual.size()), run.parallel,
                     [&](int j0, int j1) { DualGaps(j0, j1, alpha, PX, PY); });
            ForSpans(static_cast<int>(b.primal.size()), run.parallel, primal_gaps);
        }
        *energy = std::accumulate(b.dual_energy.begin(), b.dual_energy.end(), 0.0) +
                  std::accumulate(b.primal_energy.begin(), b.primal_energy.end(), 0.0);
        *gap = std::accumulate(b.dual_gap.begin(), b.dual_gap.end(), 0.0) +
               std::accumulate(b.primal_gap.begin(), b.primal_gap.end(), 0.0);
        *gap = std::max(0.0, *gap);
    }

    void Gap(const BatchRun& run, bool data, float alpha, double* energy, double* gap) {
        GapAt(run, data, alpha, b.px.data(), b.py.data(), energy, gap);
    }

    // Starts a solve: ubar = u and the row chunks of the parallel sweep.
    void Start(const TvInpaintOptions& o, BatchRun* run) {
        // Every warm start lies in the box (push-pull and the coarse start are clamped to it, the
        // cold start is its middle), so a variable the primal step passes by (tau = 0: no
        // weighted edge) already is where the step's clamp would put it.
        std::copy(b.u.begin(), b.u.end(), b.ubar.begin());
        run->parallel = b.size >= o.parallel_min_pixels;
        run->row_work = RowWork();
        // A chunk per kSweepChunkPixels, at least one per thread, and a multiple of the threads
        // (5 chunks of equal work on 2 threads end on one thread for a fifth of each block).
        const int threads = std::max(1, tbb::this_task_arena::max_concurrency());
        const int by_size = (b.size + kSweepChunkPixels - 1) / kSweepChunkPixels;
        const int parts = (std::max(threads, by_size) + threads - 1) / threads * threads;
        run->chunks =
            Chunks(run->row_work, 0, static_cast<int>(b.rows.size()), run->parallel ? parts : 1);
        run->block = BlockFor(run->chunks);
        run->repair.prepared = false;
        run->last_hot.clear();
        run->repair_skips = 0;
        run->cert_ready = false;
        run->primal_certificate = true;
    }

    // Runs the iterations up to and including iteration `last` (or max_iterations), taking
    // the energy and the gap at every stopping test; returns early, with run->st.converged
    // set, once this batch meets a tolerance of its own.
    void Advance(const TvInpaintOptions& o, int last, BatchRun* run) {
        const int np = static_cast<int>(b.primal.size());
        const bool data = o.lambda > 0.f;
        ComponentStats& st = run->st;
        // Iteration k runs the dual half of step k - 1 (ubar) and the primal half of step k.
        // The stopping test after iteration k needs a feasible pair (u in the box, |p| <= g):
        // steps k - 1 and k are plain, and a step's two halves always share their relaxation.
        const bool relaxed = rho_ != 1.f;
        const auto is_check = [&](std::int64_t k) {
            return k % o.check_every == 0 || k == o.max_iterations;
        };
        const int end = std::min(last, o.max_iterations);
        Kind kinds[kBlockIterations];
        for (int it = st.iterations + 1; it <= end;) {
            // A block of iterations up to the next stopping test (or `end`), at most run->block.
            // (64-bit: check_every and max_iterations may be as large as an int.)
            const std::int64_t every = o.check_every;
            const std::int64_t next_check =
                std::min<std::int64_t>((it + every - 1) / every * every, o.max_iterations);
            const int block_end = static_cast<int>(
                std::min<std::int64_t>({end, next_check, std::int64_t{it} + run->block - 1}));
            for (int k = it; k <= block_end; ++k) {
                const bool check = is_check(k);
                Kind& kind = kinds[k - it];
                kind.change = check && o.change_tolerance > 0.f;
                kind.relax_dual = relaxed && !check && (k == 1 || !is_check(k - 1));
                kind.relax_primal = relaxed && !check && !is_check(std::int64_t{k} + 1);
            }
            if (data) {
                IterateBlock<true>(run->chunks, kinds, block_end - it + 1);
            } else {
                IterateBlock<false>(run->chunks, kinds, block_end - it + 1);
            }
            st.iterations = block_end;
            it = block_end + 1;
            const bool check = is_check(block_end);
            const bool with_change = check && o.change_tolerance > 0.f;
            if (!check) continue;
            const float change = !with_change ? std::numeric_limits<float>::infinity()
                                 : np > 0
                                     ? *std::max_element(b.span_change.begin(), b.span_change.end())
                                     : 0.f;
            Gap(*run, data, o.huber_alpha, &st.energy, &st.gap);
            run->row_gap_taken = false;
            const double tol = o.gap_tolerance * st.energy;
            st.converged = (o.gap_tolerance > 0.f && st.gap <= tol) || change < o.change_tolerance;
            if (st.converged) return;
            const bool adapt = o.step_adapt_ratio > 0.f;
            if (adapt) ComponentTerms(run);
            // Near the tolerance, the gap at the repaired dual too (dual_repair.h): another
            // upper bound of the same energy error; the smaller one is the certificate. A repair
            // that ends 4^k times above the tolerance skips the next k tests (at most
            // kMaxRepairSkips), but never the last.
            const bool last_test = st.iterations >= o.max_iterations;
            if (run->repair_skips > 0 && !last_test) {
                --run->repair_skips;
            } else if (o.gap_tolerance > 0.f && st.gap <= o.dual_repair_trigger * tol) {
                FinishPreparing(run);
                if (!run->repair.prepared) dibr_internal::PrepareDualRepair(b, &run->repair);
                double energy = 0;
                // A third certificate, taken first while it is on: the dual the primal iterate
                // defines, repaired alike (late in a solve it is the smallest, and when it meets
                // the tolerance the repair of the iterate's dual is not needed); given up for
                // the solve once it comes out above the second.
                double primal_gap = std::numeric_limits<double>::infinity();
                if (run->primal_certificate) {
                    PrimalIterateDual(o.huber_alpha, run);
                    std::swap(b.px, run->cert_px);
                    std::swap(b.py, run->cert_py);
                    dibr_internal::RepairDual(&b, &run->repair);
                    Gap(*run, data, o.huber_alpha, &energy, &primal_gap);
                    std::swap(b.px, run->cert_px);
                    std::swap(b.py, run->cert_py);
                    if (primal_gap <= tol) {
                        st.gap = std::min(st.gap, primal_gap);
                        st.converged = true;
                        st.primal_certified = st.gap == primal_gap;
                        return;
                    }
                }
                // The gap at the repaired dual (the last gap taken: RefineHotRows reads its
                // terms).
                dibr_internal::RepairDual(&b, &run->repair);
                double gap = 0;
                Gap(*run, data, o.huber_alpha, &energy, &gap);
                dibr_internal::UndoDualRepair(&b, &run->repair);
                if (run->primal_certificate) {
                    run->primal_certificate = primal_gap <= kPrimalCertificateGiveUp * gap;
                }
                gap = std::min(gap, primal_gap);
                st.gap = std::min(st.gap, gap);
                st.converged = st.gap <= tol;
                if (st.converged) return;
                for (double r = gap / tol; r >= 4.0 && run->repair_skips < kMaxRepairSkips;
                     r /= 4.0) {
                    ++run->repair_skips;
                }
            }
            FinishPreparing(run);  // before the steps change
            if (adapt) AdaptSteps(o, run);
            if (o.hot_row_iterations > 0 && o.gap_tolerance > 0.f && !last_test &&
                st.gap <= kHotRowTrigger * tol) {
                RefineHotRows(o, data, run);
            }
            // Approaching the trigger: the repair's graph is built beside the next iterations
            // (they read what it reads and write none of it).
            if (!run->repair.prepared && o.gap_tolerance > 0.f && o.dual_repair_trigger > 0.f &&
                st.gap <= kEarlyRepairGraph * o.dual_repair_trigger * tol) {
                StartPreparing(run);
            }
        }
    }

    // Local refinement: the rows that hold most of the gap's terms at the last gap taken (the
    // repaired dual's, when it was taken) iterate o.hot_row_iterations times on their own, the
    // rest of the band held (its u and p are the boundary data of the rows refined: the steps of
    // a row read only its neighbour rows). Rows are chosen by decreasing gap until they hold
    // kHotRowShare of it, widened by kHotRowMargin rows, and refined only if they are at most
    // kHotRowMaxWork of the band's work. Each run of rows restarts from its (u, p) (ubar = u on
    // it and the row below, whose ubar its dual steps read) and ends on a plain step, then
    // restarts again, so the band's next iteration takes a feasible pair. The choice is made on
    // sums in row order and the refinement's chunks split rows as the sweep's: results do not
    // depend on the thread count.
    void RefineHotRows(const TvInpaintOptions& o, bool data, BatchRun* run) {
        const int nr = static_cast<int>(b.rows.size());
        if (!run->row_gap_taken) TakeRowGaps(run);
        run->row_gap_taken = false;
        const std::vector<double>& gap = run->row_gap;
        double total = 0.0;
        std::int64_t all_work = 0;
        for (int k = 0; k < nr; ++k) {
            total += gap[k];
            all_work += run->row_work[k];
        }
        if (!(total > 0.0)) return;
        std::vector<int>& order = run->row_order;
        order.resize(nr);
        std::iota(order.begin(), order.end(), 0);
        std::sort(order.begin(), order.end(),
                  [&](int a, int c) { return gap[a] > gap[c] || (gap[a] == gap[c] && a < c); });
        std::vector<std::uint8_t>& hot = run->row_hot;
        hot.assign(nr, 0);
        double held = 0.0;
        for (const int k : order) {
            if (held >= kHotRowShare * total) break;
            held += gap[k];
            for (int d = std::max(0, k - kHotRowMargin); d <= std::min(nr - 1, k + kHotRowMargin);
                 ++d) {
                hot[d] = 1;
            }
        }
        std::int64_t work = 0;
        for (int k = 0; k < nr; ++k) work += hot[k] ? run->row_work[k] : 0;
        if (static_cast<double>(work) > kHotRowMaxWork * static_cast<double>(all_work)) return;

        bool repeat = run->last_hot.size() == hot.size();
        for (int k = 0; k < nr && repeat; ++k) repeat = !hot[k] || run->last_hot[k];
        const int iterations = static_cast<int>(std::min<std::int64_t>(
            std::int64_t{o.hot_row_iterations} * (repeat ? kHotRowRepeatFactor : 1),
            std::numeric_limits<int>::max()));
        run->last_hot = hot;
        const bool relaxed = rho_ != 1.f;
        std::vector<std::pair<int, int>>& ranges = run->hot_ranges;
        ranges.clear();
        for (int ka = 0; ka < nr;) {
            if (!hot[ka]) {
                ++ka;
                continue;
            }
            int kb = ka;
            while (kb < nr && hot[kb]) ++kb;
            ranges.emplace_back(ka, kb);
            ka = kb;
        }
        // Runs of rows are independent (a held row lies between two): several run in parallel,
        // each on one thread; one alone is split into a chunk per thread when it is long enough
        // for blocks of kBlockIterations (shorter ones joined too often for their work; the
        // sweep's finer chunks of a large band would shorten its blocks too).
        const int parts = run->parallel ? tbb::this_task_arena::max_concurrency() : 1;
        const auto refine = [&](int ka, int kb, int range_parts) {
            const int reset_end = std::min(kb + 1, nr);
            ResetExtrapolation(ka, reset_end);
            const std::vector<int> chunks = Chunks(run->row_work, ka, kb, range_parts);
            const int block = BlockFor(chunks);
            Kind kinds[kBlockIterations];
            // Iteration t of 1..iterations; the steps next to its start and end are plain (a
            // step's primal half and the next iteration's dual half share their relaxation).
            for (int t = 1; t <= iterations;) {
                const int count = std::min(block, iterations - t + 1);
                for (int q = 0; q < count; ++q) {
                    const int k = t + q;
                    kinds[q].relax_dual = relaxed && k > 1 && k < iterations;
                    kinds[q].relax_primal = relaxed && k + 1 < iterations;
                    kinds[q].change = false;
                }
                if (data) {
                    IterateBlock<true>(chunks, kinds, count);
                } else {
                    IterateBlock<false>(chunks, kinds, count);
                }
                t += count;
            }
            ResetExtrapolation(ka, reset_end);
        };
        if (parts > 1 && ranges.size() > 1) {
            // The largest runs first, each to the thread that asks next (list scheduling by
            // decreasing work). TBB's halving split of the list gave built-in 640x480 view 1's
            // four runs at iteration 160 (826, 2 669, 1 932 and 3 977 variables) to the two
            // threads as 3 495 and 5 909 variables; largest first, 4 803 and 4 601: 2 threads,
            // medians of five alternated rounds, 12.40 -> 12.10 ms (`vantage bench restore
            // --only builtin --runs 9 --no-sweep`). Results do not change (the runs are
            // independent).
            const int nrange = static_cast<int>(ranges.size());
            std::vector<std::int64_t> range_work(nrange, 0);
            for (int j = 0; j < nrange; ++j) {
                for (int k = ranges[j].first; k < ranges[j].second; ++k)
                    range_work[j] += run->row_work[k];
            }
            std::vector<int> by_work(nrange);
            std::iota(by_work.begin(), by_work.end(), 0);
            std::sort(by_work.begin(), by_work.end(), [&](int a, int c) {
                return range_work[a] > range_work[c] || (range_work[a] == range_work[c] && a < c);
            });
            ForInOrder(nrange, [&](int j) {
                refine(ranges[by_work[j]].first, ranges[by_work[j]].second, 1);
            });
        } else {
            for (const auto& [ka, kb] : ranges)
                refine(ka, kb, kb - ka >= kHotRowMinSplitRows ? parts : 1);
        }
        std::int64_t variables = 0;
        for (const auto& [ka, kb] : ranges) variables += CountVariables(ka, kb);
        ++run->st.hot_passes;
        run->st.hot_pixel_iterations += variables * iterations;
    }

    // The gap's terms per band row, from the last gap taken.
    void TakeRowGaps(BatchRun* run) const {
        const int nr = static_cast<int>(b.rows.size());
        std::vector<double>& gap = run->row_gap;
        gap.assign(nr, 0.0);
        for (int k = 0; k < nr; ++k) {
            for (int j = b.row_dual[k]; j < b.row_dual[k + 1]; ++j) gap[k] += b.dual_gap[j];
            for (int j = b.row_primal[k]; j < b.row_primal[k + 1]; ++j) gap[k] += b.primal_gap[j];
        }
        run->row_gap_taken = true;
    }

    // ubar = u on band rows [k0, k1) (a restart of their extrapolation).
    void ResetExtrapolation(int k0, int k1) {
        for (int k = k0; k < k1; ++k) {
            for (int pc = b.rows[k].piece_begin; pc < b.rows[k].piece_end; ++pc) {
                const dibr_internal::RowPiece& piece = b.pieces[pc];
                for (int c = 0; c < C; ++c) {
                    const float* u = b.u.data() + c * n + piece.base;
                    std::copy(u + piece.x0, u + piece.x1,
                              b.ubar.data() + c * n + piece.base + piece.x0);
                }
            }
        }
    }

    // Variables stored in band rows [k0, k1).
    std::int64_t CountVariables(int k0, int k1) const {
        std::int64_t count = 0;
        for (int k = k0; k < k1; ++k) {
            for (int pc = b.rows[k].piece_begin; pc < b.rows[k].piece_end; ++pc) {
                const dibr_internal::RowPiece& piece = b.pieces[pc];
                const std::uint8_t* var = b.var.data() + piece.base;
                count += std::count(var + piece.x0, var + piece.x1, std::uint8_t{1});
            }
        }
        return count;
    }

    // Builds the repair's graph in a task of its own (a thread that waits for the iterations'
    // joins or has nothing else to do takes it).
    void StartPreparing(BatchRun* run) {
        if (run->preparing_graph) return;
        if (!run->preparing) run->preparing = std::make_unique<tbb::task_group>();
        run->preparing_graph = true;
        const dibr_internal::Band* band = &b;
        dibr_internal::DualRepair* repair = &run->repair;
        run->preparing->run([band, repair] { dibr_internal::PrepareDualRepair(*band, repair); });
    }
    // Waits for the graph StartPreparing began, if any (before anything writes the steps, and
    // before Advance returns).
    static void FinishPreparing(BatchRun* run) {
        if (!run->preparing_graph) return;
        run->preparing->wait();
        run->preparing_graph = false;
    }

    // Each component's node terms, box terms and energy of the gap just taken (at the
    // iterate's dual), summed in span order, for AdaptSteps.
    void ComponentTerms(BatchRun* run) const {
        const std::size_t nc = b.components.size();
        run->comp_nodes.assign(nc, 0.0);
        run->comp_box.assign(nc, 0.0);
        run->comp_energy.assign(nc, 0.0);
        for (std::size_t ci = 0; ci < nc; ++ci) {
            const BandComponent& comp = b.components[ci];
            double nodes = 0, box = 0, energy = 0;
            for (int j = b.row_dual[comp.row_begin]; j < b.row_dual[comp.row_end]; ++j) {
                nodes += b.dual_gap[j];
                energy += b.dual_energy[j];
            }
            for (int j = b.row_primal[comp.row_begin]; j < b.row_primal[comp.row_end]; ++j) {
                box += b.primal_gap[j];
                energy += b.primal_energy[j];
            }
            run->comp_nodes[ci] = nodes;
            run->comp_box[ci] = box;
            run->comp_energy[ci] = energy;
        }
    }

    // Adaptive steps. Late in a solve the gap's node terms (dual_gap over a component's dual
    // spans) vanish while its box terms (primal_gap: |div p| times the distance to the box's
    // far bound) decay slowly; a longer primal step lets u follow div p sooner. So a component
    // whose node terms are below o.step_adapt_ratio of its box terms has its primal / dual step
    // ratio raised by sqrt(ratio / (node / box)): by at most kMaxStepGrowthPerTest at a test and
    // o.step_adapt_max_growth in all, and not for less than kMinStepGrowth. Raising the ratio
    // raises the node terms, so the rule settles; it never lowers the ratio (lowering it too
    // oscillated). Once the component's relative gap is below o.step_adapt_min_gap it goes back
    // to its first steps and adapts no more (step_growth = -1): long primal steps carry the
    // float rounding of div p into u. Sums in span order: thread-count independent.
    void AdaptSteps(const TvInpaintOptions& o, BatchRun* run) {
        const bool huber = o.huber_alpha > 0.f;
        for (std::size_t ci = 0; ci < b.components.size(); ++ci) {
            BandComponent& comp = b.components[ci];
            if (comp.step_growth < 0.f) continue;  // settled
            const double nodes = run->comp_nodes[ci], box = run->comp_box[ci],
                         energy = run->comp_energy[ci];
            if (nodes + box < o.step_adapt_min_gap * energy) {  // back to the first steps
                if (comp.step_growth != 1.f) {
                    ScaleSteps(comp, 1.f / comp.step_growth, huber);
                    comp.step_scale /= comp.step_growth;
                }
                comp.step_growth = -1.f;
                continue;
            }
            if (!(box > 0.0) || !(nodes < o.step_adapt_ratio * box)) continue;
            const double want =
                nodes > 0.0 ? std::sqrt(o.step_adapt_ratio * box / nodes) : kMaxStepGrowthPerTest;
            const auto m = static_cast<float>(std::min<double>(
                {want, kMaxStepGrowthPerTest, o.step_adapt_max_growth / comp.step_growth}));
            if (!(m >= kMinStepGrowth)) continue;
            comp.step_growth *= m;
            comp.step_scale *= m;
            run->st.step_growth = std::max(run->st.step_growth, comp.step_growth);
            ScaleSteps(comp, m, huber);
        }
    }

    // tau x m, sigma / m (the product, hence the step condition, unchanged); the Huber shrink
    // 1 / (1 + sigma alpha / g) and the data prox factors follow sigma and tau.
    __attribute__((noinline)) VANTAGE_SIMD_CLONES void ScaleRange(
        std::size_t i0, std::size_t i1, float m, bool huber, bool data) {
        const float inv_m = 1.f / m;
        float* __restrict tau = b.tau.data();
        float* __restrict sx = b.sx.data();
        float* __restrict sy = b.sy.data();
        float* __restrict sh = b.shrink.data();
        VANTAGE_IVDEP
        for (std::size_t i = i0; i < i1; ++i) {
            tau[i] *= m;
            sx[i] *= inv_m;
            sy[i] *= inv_m;
        }
        if (huber) {
            // 1 / (1 + a / m) with a = 1 / sh - 1: m sh / (m sh + 1 - sh).
            VANTAGE_IVDEP
            for (std::size_t i = i0; i < i1; ++i) sh[i] = m * sh[i] / (m * sh[i] + (1.f - sh[i]));
        }
        if (data) dibr_internal::SetDataProx(&b, i0, i1);
    }

    // On one thread: a parallel loop here cost 4x the pass (17 against 4 us for 20 000 pixels,
    // 2 threads), the other thread being asleep or busy with other batches.
    void ScaleSteps(const BandComponent& comp, float m, bool huber) {
        ScaleRange(static_cast<std::size_t>(comp.storage_begin),
                   static_cast<std::size_t>(comp.storage_begin + comp.stored), m, huber,
                   !b.c1.empty());
    }
};

// One-pixel hole (1 channel, hard constraint): E(t) = sum of g h_alpha(|z_k(t)|) over the three
// nodes that touch the pixel (directional: h_{g alpha}(|(g_x z_x, g_y z_y)|), g = max(g_x, g_y))
// is convex in t; bisection on a monotone selection of E'(t) in the
// box finds the minimiser to the float it is stored as (the bracket stops halving once both
// of its ends round to one float). No iteration of the primal-dual solver needed.
float SolveSinglePixel(
    const BandInputs& in, int y, int x, float alpha, float lo, float hi, double* energy) {
    const cv::Mat& f = *in.image;
    const int W = f.cols, H = f.rows;
    auto val = [&](int yy, int xx) { return static_cast<double>(f.ptr<float>(yy)[xx]); };
    const bool has_w = in.weights && !in.weights->empty();
    const bool dir = has_w && in.weights->channels() == 2;
    struct Weight {
        double gx, gy;
    };
    auto wgt = [&](int yy, int xx) {
        if (!has_w) return Weight{1.0, 1.0};
        const float* w = in.weights->ptr<float>(yy);
        return dir ? Weight{w[2 * xx], w[2 * xx + 1]} : Weight{w[xx], w[xx]};
    };
    struct Term {
        Weight g;
        double ax, ay, bx, by;  // z(t) = (ax + bx t, ay + by t)
    };
    Term terms[3];
    int nt = 0;
    const bool ex = x + 1 < W, ey = y + 1 < H;
    terms[nt++] = {wgt(y, x), ex ? val(y, x + 1) : 0.0, ey ? val(y + 1, x) : 0.0, ex ? -1.0 : 0.0,
                   ey ? -1.0 : 0.0};
    if (x > 0) {
        terms[nt++] = {wgt(y, x - 1), -val(y, x - 1), ey ? val(y + 1, x - 1) - val(y, x - 1) : 0.0,
                       1.0, 0.0};
    }
    if (y > 0) {
        terms[nt++] = {wgt(y - 1, x), ex ? val(y - 1, x + 1) - val(y - 1, x) : 0.0, -val(y - 1, x),
                       0.0, 1.0};
    }
    // Term k is h_beta(r) with r = |(g_x z_x, g_y z_y)| and beta = max(g_x, g_y) alpha, i.e.
    // g h_alpha(|z|) when g_x = g_y = g.
    auto deriv = [&](double t) {
        double d = 0;
        for (int k = 0; k < nt; ++k) {
            const Term& q = terms[k];
            const double zx = q.ax + q.bx * t, zy = q.ay + q.by * t;
            const double wx = q.g.gx * zx, wy = q.g.gy * zy;
            const double r = std::sqrt(wx * wx + wy * wy);
            if (r <= 0) continue;  // 0 lies in the subdifferential of this term
            const double beta = std::max(q.g.gx, q.g.gy) * alpha;
            const double psi = beta > 0 ? std::min(r / beta, 1.0) : 1.0;
            d += psi * (wx * q.g.gx * q.bx + wy * q.g.gy * q.by) / r;
        }
        return d;
    };
    double a = lo, c = hi;
    for (int it = 0; it < 64 && a < c; ++it) {
        if (static_cast<float>(a) == static_cast<float>(c)) break;
        const double m = 0.5 * (a + c);
        if (m <= a || m >= c) break;
        (deriv(m) > 0 ? c : a) = m;
    }
    const double t = 0.5 * (a + c);
    double e = 0;
    for (int k = 0; k < nt; ++k) {
        const Term& q = terms[k];
        const double wx = q.g.gx * (q.ax + q.bx * t), wy = q.g.gy * (q.ay + q.by * t);
        e += Huber(std::sqrt(wx * wx + wy * wy), std::max(q.g.gx, q.g.gy) * alpha);
    }
    *energy = e;
    return static_cast<float>(t);
}

template <int C>
void StartBand(const TvInpaintOptions& o, Band* band, BatchRun* run) {
    dibr_internal::Finalize(o.step_scale, o.auto_step_factor, o.tau, o.sigma, o.huber_alpha,
                            o.lambda, band, o.parallel_min_pixels);
    if (band->directional) {
        BandSolver<C, true>(*band, o.relaxation).Start(o, run);
    } else {
        BandSolver<C, false>(*band, o.relaxation).Start(o, run);
    }
}

template <int C, bool kDir>
void AdvanceBandAs(const TvInpaintOptions& o, int last, Band* band, BatchRun* run) {
    BandSolver<C, kDir> solver(*band, o.relaxation);
    solver.Advance(o, last, run);
    solver.FinishPreparing(run);
}
template <int C>
void AdvanceBand(const TvInpaintOptions& o, int last, Band* band, BatchRun* run) {
    if (band->directional) {
        AdvanceBandAs<C, true>(o, last, band, run);
    } else {
        AdvanceBandAs<C, false>(o, last, band, run);
    }
}

}  // namespace

struct TvInpainter::Scratch {
    dibr_internal::Components components;
    std::vector<Band> bands;                // one per batch, reused between calls
    std::vector<std::vector<int>> batches;  // components per batch
    std::vector<int> singles;               // one-pixel components solved directly
    std::vector<BatchRun> runs;             // one per batch
    std::vector<ComponentStats> batch_stats, single_stats;
    // kCoarseToFine: the 2x coarser problem, its solver and the upsampled warm start.
    std::unique_ptr<TvInpainter> coarse;
    cv::Mat coarse_image, initial;
    cv::Mat1b coarse_known;
    cv::Mat coarse_weights;
};

TvInpainter::TvInpainter(const TvInpaintOptions& options)
    : options_(options), scratch_(std::make_unique<Scratch>()) {
    options_.Validate();
}
TvInpainter::~TvInpainter() = default;
TvInpainter::TvInpainter(TvInpainter&&) noexcept = default;
TvInpainter& TvInpainter::operator=(TvInpainter&&) noexcept = default;

namespace {

// Checks the inputs; returns the number of unknown and known pixels.
// Sums count(y) over rows [0, rows) in parallel, a row whose count is negative being invalid:
// the sum over the valid rows and the first invalid row (rows if none), whatever the thread
// count, so that a caller can report the first invalid value in row order.
struct RowScan {
    std::int64_t sum = 0;
    int first_bad = std::numeric_limits<int>::max();
};
template <typename F>
RowScan ScanRows(int rows, F&& count) {
    RowScan n = tbb::parallel_reduce(
        tbb::blocked_range<int>(0, rows, 16), RowScan(),
        [&](const tbb::blocked_range<int>& r, RowScan acc) {
            for (int y = r.begin(); y != r.end(); ++y) {
                const int c = count(y);
                if (c < 0) {
                    acc.first_bad = std::min(acc.first_bad, y);
                } else {
                    acc.sum += c;
                }
            }
            return acc;
        },
        [](RowScan a, const RowScan& b) {
            a.sum += b.sum;
            a.first_bad = std::min(a.first_bad, b.first_bad);
            return a;
        });
    n.first_bad = std::min(n.first_bad, rows);
    return n;
}

void ValidateInputs(const cv::Mat& image,
                    const cv::Mat1b& known,
                    const cv::Mat& weights,
                    std::int64_t* holes,
                    std::int64_t* knowns) {
    VANTAGE_CHECK_ARG(!image.empty(), "TvInpainter: empty image");
    VANTAGE_CHECK_ARG(image.depth() == CV_32F && image.channels() >= 1 && image.channels() <= 4,
                      "TvInpainter: image type " << cv::typeToString(image.type())
                                                 << ", need CV_32FC1..CV_32FC4");
    VANTAGE_CHECK_ARG(known.size() == image.size(),
                      "TvInpainter: known mask is " << known.cols << "x" << known.rows << ", image "
                                                    << image.cols << "x" << image.rows);
    VANTAGE_CHECK_ARG(weights.empty() || weights.type() == CV_32FC1 || weights.type() == CV_32FC2,
                      "TvInpainter: weights type " << cv::typeToString(weights.type())
                                                   << ", need CV_32FC1 (g) or CV_32FC2 (g_x, g_y)");
    VANTAGE_CHECK_ARG(weights.empty() || weights.size() == image.size(),
                      "TvInpainter: weights are " << weights.cols << "x" << weights.rows
                                                  << ", image " << image.cols << "x" << image.rows);
    const int WC = weights.empty() ? 0 : weights.channels();
    const int C = image.channels();
    // Row y's unknown pixels; throws naming the first invalid value of the row, if any.
    const auto check_row = [&](int y, bool report) {
        const float* v = image.ptr<float>(y);
        const std::uint8_t* k = known[y];
        int unknown = 0;
        for (int x = 0; x < image.cols; ++x) unknown += k[x] == 0;
        // Every value finite (s - s is NaN for NaN and inf), known or not: one float loop that
        // vectorizes; only a row holding a non-finite value looks at which pixels are known.
        const int n = image.cols * C;
        int finite = 1;
        for (int i = 0; i < n; ++i) finite &= (v[i] - v[i]) == 0.f;
        bool ok = finite != 0;
        if (!ok) {
            ok = true;
            for (int x = 0; x < image.cols; ++x) {
                for (int c = 0; c < C; ++c) {
                    const float s = v[x * C + c];
                    ok &= (k[x] == 0) | ((s - s) == 0.f);
                }
            }
        }
        if (!ok && report) {
            for (int x = 0; x < image.cols; ++x) {
                for (int c = 0; c < C; ++c) {
                    VANTAGE_CHECK_ARG(k[x] == 0 || std::isfinite(v[x * C + c]),
                                      "TvInpainter: known pixel (u="
                                          << x << ", v=" << y << ") channel " << c << " is "
                                          << v[x * C + c] << "; known values must be finite");
                }
            }
        }
        if (!weights.empty()) {
            const float* w = weights.ptr<float>(y);
            // An int, not a bool: GCC 12 vectorizes the loop only then. With the mask's loop
            // in RestoreDepth, callgrind over a 7-Scenes frame's restore: 11.8 M -> 3.9 M
            // instructions; built-in 640x480 on 2 threads, medians of five alternated rounds,
            // view 0 12.65 -> 12.46 ms, view 1 12.11 -> 11.78 ms.
            int wok = 1;
            const int nw = image.cols * WC;
            for (int i = 0; i < nw; ++i) wok &= (w[i] >= 0.f) & (w[i] <= FLT_MAX);
            if (!wok && report) {
                for (int i = 0; i < nw; ++i) {
                    VANTAGE_CHECK_ARG(w[i] >= 0.f && w[i] <= FLT_MAX,
                                      "TvInpainter: weight at (u="
                                          << i / WC << ", v=" << y << ")"
                                          << (WC == 2 ? (i % 2 ? " (y)" : " (x)") : "") << " is "
                                          << w[i] << "; weights must be finite and >= 0");
                }
            }
            ok = ok && wok;
        }
        return ok ? unknown : -1;
    };
    // Rows in parallel; the first invalid row, if any, is checked again to report its first
    // invalid value, as a sequential scan would.
    const RowScan n = ScanRows(image.rows, [&](int y) { return check_row(y, false); });
    if (n.first_bad < image.rows) check_row(n.first_bad, true);
    const std::int64_t nh = n.sum;
    *holes = nh;
    *knowns = static_cast<std::int64_t>(image.total()) - nh;
}

// The 2x coarser problem of a pyramid solve: a coarse pixel is known when any pixel of its 2x2
// block is, with their mean; its weight is the block's minimum (colour edges survive), per
// direction for directional weights.
void Downsample(const cv::Mat& image,
                const cv::Mat1b& known,
                const cv::Mat& weights,
                cv::Mat* coarse_image,
                cv::Mat1b* coarse_known,
                cv::Mat* coarse_weights) {
    const int W = image.cols, H = image.rows, C = image.channels();
    const int WC = weights.empty() ? 0 : weights.channels();
    const int cw = (W + 1) / 2, ch = (H + 1) / 2;
    coarse_image->create(ch, cw, image.type());
    coarse_known->create(ch, cw);
    if (weights.empty()) {
        coarse_weights->release();
    } else {
        coarse_weights->create(ch, cw, weights.type());
    }
    tbb::parallel_for(tbb::blocked_range<int>(0, ch, 8), [&](const tbb::blocked_range<int>& r) {
        for (int Y = r.begin(); Y != r.end(); ++Y) {
            const int y0 = 2 * Y, y1 = std::min(2 * Y + 1, H - 1);
            float* out = coarse_image->ptr<float>(Y);
            std::uint8_t* kout = (*coarse_known)[Y];
            for (int X = 0; X < cw; ++X) {
                const int x0 = 2 * X, x1 = std::min(2 * X + 1, W - 1);
                float sum[dibr_internal::kMaxChannels] = {};
                int cnt = 0;
                float wmin[2] = {std::numeric_limits<float>::infinity(),
                                 std::numeric_limits<float>::infinity()};
                for (int y = y0; y <= y1; ++y) {
                    const float* in = image.ptr<float>(y);
                    const std::uint8_t* k = known[y];
                    const float* w = weights.empty() ? nullptr : weights.ptr<float>(y);
                    for (int x = x0; x <= x1; ++x) {
                        for (int c = 0; c < WC; ++c) wmin[c] = std::min(wmin[c], w[x * WC + c]);
                        if (!k[x]) continue;
                        ++cnt;
                        for (int c = 0; c < C; ++c) sum[c] += in[x * C + c];
                    }
                }
                for (int c = 0; c < C; ++c) out[X * C + c] = cnt ? sum[c] / cnt : 0.f;
                kout[X] = cnt ? 255 : 0;
                for (int c = 0; c < WC; ++c) coarse_weights->ptr<float>(Y)[X * WC + c] = wmin[c];
            }
        }
    });
}

// Bilinear upsampling of the coarse solution (pixel-centre aligned: fine y sits at coarse
// 0.5 y - 0.25), evaluated at the unknown pixels only.
void UpsampleUnknown(const cv::Mat& coarse, const cv::Mat1b& known, cv::Mat* fine) {
    const int W = known.cols, H = known.rows, C = coarse.channels();
    const int cw = coarse.cols, ch = coarse.rows;
    fine->create(H, W, coarse.type());
    tbb::parallel_for(tbb::blocked_range<int>(0, H, 8), [&](const tbb::blocked_range<int>& r) {
        for (int y = r.begin(); y != r.end(); ++y) {
            const float cy = 0.5f * y - 0.25f;
            const int yf = static_cast<int>(std::floor(cy));
            const float ty = cy - static_cast<float>(yf);
            const float* ra = coarse.ptr<float>(std::clamp(yf, 0, ch - 1));
            const float* rb = coarse.ptr<float>(std::clamp(yf + 1, 0, ch - 1));
            const std::uint8_t* k = known[y];
            float* out = fine->ptr<float>(y);
            for (int x = 0; x < W; ++x) {
                if (k[x]) continue;
                const float cx = 0.5f * x - 0.25f;
                const int xf = static_cast<int>(std::floor(cx));
                const float tx = cx - static_cast<float>(xf);
                const int xa = std::clamp(xf, 0, cw - 1), xb = std::clamp(xf + 1, 0, cw - 1);
                for (int c = 0; c < C; ++c) {
                    const float top = (1 - tx) * ra[xa * C + c] + tx * ra[xb * C + c];
                    const float bot = (1 - tx) * rb[xa * C + c] + tx * rb[xb * C + c];
                    out[x * C + c] = (1 - ty) * top + ty * bot;
                }
            }
        }
    });
}

}  // namespace

TvInpaintResult TvInpainter::Inpaint(const cv::Mat& image,
                                     const cv::Mat1b& known,
                                     const cv::Mat& weights) {
    const auto t0 = std::chrono::steady_clock::now();
    const TvInpaintOptions& o = options_;
    std::int64_t holes = 0, knowns = 0;
    ValidateInputs(image, known, weights, &holes, &knowns);
    TvInpaintResult res;
    res.hole_pixels = holes;
    auto finish = [&]() {
        res.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        return res;
    };
    if (holes == 0 || knowns == 0) {
        res.image = image.clone();
        res.converged = holes == 0;
        res.unfilled_pixels = holes;  // knowns == 0: nothing to inpaint from (a defined result)
        return finish();
    }
    const int C = image.channels();
    Scratch& s = *scratch_;
    // The result starts as a copy of the input, made beside the labelling (much of which runs
    // on one thread): at 640x480 the copy, page faults included, was 80 us of 12 ms.
    tbb::parallel_invoke([&] { res.image = image.clone(); },
                         [&] {
                             dibr_internal::FindComponents(
                                 known, o.lambda > 0.f ? o.data_ring_px : 0, &s.components);
                         });
    const dibr_internal::Components& comps = s.components;
    const int ncomp = static_cast<int>(comps.boxes.size());
    const bool direct = o.direct_single_pixels && C == 1 && o.lambda <= 0.f;

    // Batches of whole components in decreasing size: a large component is a batch of its
    // own, small ones share one so that a pass iterates them together. Independent of threads.
    s.batches.clear();
    s.singles.clear();
    std::int64_t open_area = 0;
    for (const int c : comps.order) {
        if (direct && comps.areas[c] == 1) {
            s.singles.push_back(c);
            continue;
        }
        if (open_area == 0) s.batches.emplace_back();
        s.batches.back().push_back(c);
        open_area += comps.areas[c];
        if (open_area >= o.batch_variables) open_area = 0;
    }
    const int nbatch = static_cast<int>(s.batches.size());
    if (static_cast<int>(s.bands.size()) < nbatch) s.bands.resize(nbatch);
    s.batch_stats.assign(nbatch, ComponentStats());
    s.single_stats.assign(s.singles.size(), ComponentStats());

    BandInputs in;
    in.image = &image;
    in.known = &known;
    in.weights = &weights;
    in.components = &comps;
    in.channels = C;
    in.data_term = o.lambda > 0.f;
    in.preconditioned = o.step_rule == TvStepRule::kPreconditioned;
    in.parallel_min_pixels = o.parallel_min_pixels;
    const bool push_pull = o.warm_start != TvWarmStart::kMean;
    if (o.warm_start == TvWarmStart::kInput) {
        in.initial = &image;
        in.initial_partial = true;
    }

    // Coarse-to-fine warm start: most iterations of a cold start only carry boundary values
    // inwards, which the coarser level does at a quarter of the cost per iteration (and
    // recursively). Small problems keep push-pull.
    std::int64_t coarse_pixel_iterations = 0;
    if (o.warm_start == TvWarmStart::kCoarseToFine && ncomp > 0 &&
        comps.areas[comps.order[0]] >= o.coarse_min_variables &&
        (image.cols + 1) / 2 >= o.coarse_min_size_px &&
        (image.rows + 1) / 2 >= o.coarse_min_size_px) {
        if (!s.coarse) {
            TvInpaintOptions co = o;
            co.huber_alpha = 2.f * o.huber_alpha;  // u per coarse pixel: twice the slope
            s.coarse = std::make_unique<TvInpainter>(co);
        }
        Downsample(image, known, weights, &s.coarse_image, &s.coarse_known, &s.coarse_weights);
        const TvInpaintResult cr = s.coarse->Inpaint(s.coarse_image, s.coarse_known,
                                                     s.coarse_weights);
        coarse_pixel_iterations = cr.pixel_iterations;
        UpsampleUnknown(cr.image, known, &s.initial);
        in.initial = &s.initial;
    }

    // One-pixel holes are exact; their energy counts in the relative gap of the call.
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, s.singles.size(), 64),
                      [&](const tbb::blocked_range<std::size_t>& r) {
                          for (std::size_t j = r.begin(); j != r.end(); ++j) {
                              const cv::Rect& box = comps.boxes[s.singles[j]];
                              ComponentStats& st = s.single_stats[j];
                              // Its 8 neighbours are known (or outside the image).
                              float lo = std::numeric_limits<float>::infinity(), hi = -lo;
                              for (int yy = std::max(box.y - 1, 0);
                                   yy <= std::min(box.y + 1, image.rows - 1); ++yy) {
                                  for (int xx = std::max(box.x - 1, 0);
                                       xx <= std::min(box.x + 1, image.cols - 1); ++xx) {
                                      if (!known(yy, xx)) continue;
                                      lo = std::min(lo, image.ptr<float>(yy)[xx]);
                                      hi = std::max(hi, image.ptr<float>(yy)[xx]);
                                  }
                              }
                              res.image.ptr<float>(box.y)[box.x] =
                                  lo == hi ? lo
                                           : SolveSinglePixel(in, box.y, box.x, o.huber_alpha, lo,
                                                              hi, &st.energy);
                              st.exact = 1;
                              st.converged = true;
                              st.variables = 1;
                          }
                      });

    // Set-up: the bands of the batches (independent problems: any order, any thread); the
    // components with a constant boundary are written at once. A batch is set up in the first
    // round, by the thread that then iterates it, so that no thread waits for the set-up of
    // the largest band before it iterates the others.
    s.runs.resize(nbatch);
    for (int bi = 0; bi < nbatch; ++bi) s.runs[bi].active = true;
    const auto set_up = [&](int bi) {
        Band& b = s.bands[bi];
        ComponentStats& st = s.batch_stats[bi];
        BatchRun& run = s.runs[bi];
        run.st = ComponentStats();
        run.active = false;
        b.Clear();
        for (const int c : s.batches[bi]) {
            float constant[dibr_internal::kMaxChannels];
            if (dibr_internal::AppendComponent(in, c + 1, comps.boxes[c], push_pull, &b,
                                               constant)) {
                continue;
            }
            // A constant boundary: the constant has energy 0, the minimum.
            const cv::Rect& box = comps.boxes[c];
            for (int y = box.y; y < box.y + box.height; ++y) {
                const int* lab = comps.labels[y];
                float* out = res.image.ptr<float>(y);
                for (int x = box.x; x < box.x + box.width; ++x) {
                    if (lab[x] != c + 1) continue;
                    for (int ch = 0; ch < C; ++ch) out[x * C + ch] = constant[ch];
                }
            }
            ++st.exact;
            st.variables += comps.areas[c];
        }
        st.converged = true;
        if (b.components.empty()) return;
        dibr_internal::WithChannels(C, [&](auto c) { StartBand<decltype(c)::value>(o, &b, &run); });
        run.active = true;
    };

    // Rounds of about kRoundIterations iterations (whole intervals between stopping tests,
    // at least one): every active batch iterates in parallel until it meets a tolerance of
    // its own, reaches max_iterations or ends the round; after a round, all stop once the gap
    // summed over every batch meets gap_tolerance against the energy summed over the call (a
    // batch of little energy need not meet the relative gap alone). The decision is taken on
    // sums in batch order, so it does not depend on the thread count. Rounds are long because
    // each round's end idles a thread: rounds of 100 iterations cost 9% of the 320x180
    // restore in `vantage bench dibr`, which stops at the default 400 iterations, rounds of
    // 400 nothing there.
    double exact_energy = 0;
    for (const ComponentStats& st : s.single_stats) exact_energy += st.energy;
    bool all_within_gap = false;
    std::vector<int> active;
    constexpr int kRoundIterations = 400;
    const std::int64_t round_length =
        std::int64_t{std::max(1, kRoundIterations / o.check_every)} * o.check_every;
    for (int round = 1;; ++round) {
        const int last = static_cast<int>(
            std::min<std::int64_t>(std::int64_t{round} * round_length, o.max_iterations));
        active.clear();
        for (int bi = 0; bi < nbatch; ++bi) {
            if (s.runs[bi].active) active.push_back(bi);
        }
        if (active.empty()) break;
        tbb::parallel_for(tbb::blocked_range<std::size_t>(0, active.size(), 1),
                          [&](const tbb::blocked_range<std::size_t>& r) {
                              for (std::size_t j = r.begin(); j != r.end(); ++j) {
                                  const int bi = active[j];
                                  if (round == 1) set_up(bi);
                                  if (!s.runs[bi].active) continue;
                                  dibr_internal::WithChannels(C, [&](auto c) {
                                      AdvanceBand<decltype(c)::value>(o, last, &s.bands[bi],
                                                                      &s.runs[bi]);
                                  });
                              }
                          });
        double gap = 0, energy = exact_energy;
        for (int bi = 0; bi < nbatch; ++bi) {
            gap += s.runs[bi].st.gap;
            energy += s.runs[bi].st.energy;
        }
        all_within_gap = o.gap_tolerance > 0.f && gap <= o.gap_tolerance * energy;
        for (const int bi : active) {
            BatchRun& run = s.runs[bi];
            run.active = run.active && !all_within_gap && !run.st.converged &&
                         run.st.iterations < o.max_iterations;  // (set-up may end it)
        }
    }

    // Write-back of the iterated batches.
    tbb::parallel_for(tbb::blocked_range<int>(0, nbatch, 1), [&](const tbb::blocked_range<int>& r) {
        for (int bi = r.begin(); bi != r.end(); ++bi) {
            Band& b = s.bands[bi];
            if (b.components.empty()) continue;
            ComponentStats& st = s.batch_stats[bi];
            const int exact = st.exact;
            const std::int64_t exact_vars = st.variables;
            st = s.runs[bi].st;
            st.converged = st.converged || all_within_gap;
            st.exact = exact;
            st.iterated_variables = b.num_variables();
            st.variables = exact_vars + st.iterated_variables;
            st.stored = b.size;
            dibr_internal::WriteBack(b, &res.image);
        }
    });

    res.components = ncomp;
    res.converged = true;
    for (const auto* list : {&s.batch_stats, &s.single_stats}) {
        for (const ComponentStats& st : *list) {
            res.iterations = std::max(res.iterations, st.iterations);
            res.pixel_iterations +=
                static_cast<std::int64_t>(st.iterations) * st.iterated_variables;
            res.energy += st.energy;
            res.gap += st.gap;
            res.converged = res.converged && st.converged;
            res.exact_components += st.exact;
            res.step_growth = std::max(res.step_growth, st.step_growth);
            res.hot_row_passes += st.hot_passes;
            res.primal_certified += st.primal_certified ? 1 : 0;
            res.pixel_iterations += st.hot_pixel_iterations;
            res.variable_pixels += st.variables;
            res.band_pixels += st.stored;
        }
    }
    res.pixel_iterations += coarse_pixel_iterations;
    res.relative_gap = res.energy > 0 ? res.gap / res.energy : 0.0;
    return finish();
}

TvInpaintResult TvInpainter::RestoreDepth(const DepthImage& depth_m, const cv::Mat& weights) {
    VANTAGE_CHECK_ARG(!depth_m.empty(), "TvInpainter::RestoreDepth: empty depth image");
    cv::Mat1b known(depth_m.size());
    // The mask row by row in parallel; the first row holding NaN or inf names its first one.
    const auto mask_row = [&](int y) {
        const float* d = depth_m[y];
        std::uint8_t* k = known[y];
        // (The width in a local and an int flag, so that the loop vectorizes: the mask's byte
        // stores may alias depth_m.cols, and GCC 12 does not vectorize a bool's &=.)
        const int W = depth_m.cols;
        int ok = 1;
        for (int x = 0; x < W; ++x) {
            ok &= (d[x] - d[x]) == 0.f;
            k[x] = d[x] > 0.f ? 255 : 0;
        }
        return ok ? 0 : -1;
    };
    const int first_bad = ScanRows(depth_m.rows, mask_row).first_bad;
    if (first_bad < depth_m.rows) {
        const float* d = depth_m[first_bad];
        for (int x = 0; x < depth_m.cols; ++x) {
            VANTAGE_CHECK_ARG(std::isfinite(d[x]), "TvInpainter::RestoreDepth: depth at (u="
                                                       << x << ", v=" << first_bad << ") is "
                                                       << d[x]
                                                       << "; NaN and inf are never "
                                                          "stored (0 = invalid)");
        }
    }
    return Inpaint(depth_m, known, weights);
}

}  // namespace vantage
