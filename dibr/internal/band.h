#pragma once
/// @file
/// The narrow band of connected components of unknown pixels, indexed once as row spans of
/// structure-of-arrays storage (DESIGN-NOTES "TV inpainting").
///
/// A Band holds one or more whole components (a batch: small components share one storage so
/// that one pass iterates them all). Row k of a component covers image row rows[k].y and is
/// stored as pieces: runs of columns that its own steps and those of the rows next to it read
/// (runs at most kMergeGap apart merged). Pixel (y, x) of piece P is stored at index P.base + x,
/// so the right neighbour is i + 1, and a span of the kernels (inside one piece, its vertical
/// neighbours inside one piece of the next row) has one constant offset to the row below or
/// above: every inner loop runs over contiguous memory and vectorizes. A row of a component
/// that spans the image thus stores its holes and their rings, not the whole width between
/// them. Each component has a padding row above and below and a padding column on each side
/// of every piece; padding is read but never updated, padding outside the image holds 0 and
/// has zero dual steps, which realises the Neumann boundary of the forward-difference gradient
/// (and the zero flux of its adjoint, the backward-difference divergence).
///
/// Dual node i (the forward-difference gradient at pixel i) is active when it touches a
/// variable; inactive nodes have radius 0, so their dual stays 0 and they contribute nothing.
/// The kernels' span lists hold only the runs of active nodes and of variables, runs at most
/// kMergeGap apart merged and each span rounded up to whole vectors.
/// The inactive nodes and fixed pixels a span takes in are left as they are: zero radius keeps
/// p = 0, zero tau keeps u (the primal step never clamps a fixed pixel into the box).

#include <cstdint>
#include <limits>
#include <opencv2/core.hpp>
#include <type_traits>
#include <vector>

#include "dibr/internal/components.h"

namespace vantage::dibr_internal {

constexpr int kMaxChannels = 4;

/// The kernels' vector width in floats (AVX2). Every stored piece is followed by kSlack slots
/// of storage, so that a span can end on a whole vector: the rounded-up nodes are inactive and
/// the rounded-up pixels fixed, which the steps leave as they are.
constexpr int kLanes = 8;
constexpr int kSlack = kLanes - 1;
/// Runs of active nodes (or of variables) in a row that are at most this many nodes (pixels)
/// apart are iterated as one span: a span's set-up costs about as much as that many lanes.
constexpr int kMergeGap = 16;

/// A closed column interval [lo, hi].
struct ColumnInterval {
    int lo = 0, hi = -1;
};

/// A stored run of a row: image columns [x0, x1) (may reach -1 and width: padding) at storage
/// base + x (base possibly negative); kSlack slots of slack follow at base + x1.
struct RowPiece {
    int x0 = 0, x1 = 0;
    int base = 0;
};

/// One stored row of a component: its pieces, in increasing columns.
struct SpanRow {
    int y = 0;                           // image row (may be -1 or height: padding)
    int piece_begin = 0, piece_end = 0;  // into Band::pieces
};

/// Contiguous storage ranges the kernels iterate, with the vertical neighbour offset.
struct DualSpan {
    int i0, i1, down;  // nodes [i0, i1); the pixel below node i is i + down
};
struct PrimalSpan {
    int i0, i1, up;  // pixels [i0, i1); the node above pixel i is i + up
    int component;   // index into Band::components (its box bounds)
};

/// One component of a band.
struct BandComponent {
    int label = 0;
    int row_begin = 0, row_end = 0;  // its rows in Band::rows, padding rows included
    int num_variables = 0;
    int storage_begin = 0;                               // its first storage index
    std::int64_t stored = 0;                             // stored pixels
    float lo[kMaxChannels] = {}, hi[kMaxChannels] = {};  // box of the known values it sees
                                                         // (the maximum principle)
    float step_scale = 1.f;
    float step_growth = 1.f;  // step_scale over its first value (adaptive steps; -1 once the
                              // component is back at its first steps for good)
};

/// Calls f(std::integral_constant<int, C>()) for a run-time channel count C in [1, 4]
/// (kernels with the channel loop unrolled).
template <typename F>
void WithChannels(int channels, F&& f) {
    switch (channels) {
        case 1:
            return f(std::integral_constant<int, 1>());
        case 2:
            return f(std::integral_constant<int, 2>());
        case 3:
            return f(std::integral_constant<int, 3>());
        default:
            return f(std::integral_constant<int, 4>());
    }
}

/// Inputs shared by all components of one call.
struct BandInputs {
    const cv::Mat* image = nullptr;  // CV_32FC(channels)
    const cv::Mat1b* known = nullptr;
    const cv::Mat* weights = nullptr;        // CV_32FC1 (g per pixel) or CV_32FC2 (g_x, g_y per
                                             // pixel: directional); empty: g = 1
    const Components* components = nullptr;  // the variables' components (labels, runs)
    const cv::Mat* initial = nullptr;    // warm start at the unknown pixels (same type as
                                         // image, e.g. an upsampled coarse solution), or null
    bool initial_partial = false;        // initial has non-finite values where push-pull
                                         // (or the mid fill) starts instead
    int channels = 1;
    bool data_term = false;  // variables that are known carry the data term
    bool preconditioned = true;
    // A component storing at least this many pixels runs its set-up's row passes in parallel
    // (the results do not depend on it).
    std::int64_t parallel_min_pixels = std::numeric_limits<std::int64_t>::max();
};

/// The storage of a batch of components, with the solver state.
struct Band {
    int channels = 1;
    bool preconditioned = true;
    bool directional = false;  // per-direction weights (g_x, g_y): ix, iy, wx, wy are set
    int size = 0;  // stored pixels
    std::vector<BandComponent> components;
    std::vector<SpanRow> rows;
    std::vector<RowPiece> pieces;
    std::vector<DualSpan> dual;
    std::vector<PrimalSpan> primal;
    // Row k's spans are dual[row_dual[k], row_dual[k + 1]) and primal[row_primal[k],
    // row_primal[k + 1]) (rows.size() + 1 entries each): a sweep can take the rows in order.
    std::vector<int> row_dual, row_primal;
    // Per stored pixel (channel-planar arrays hold channels * size floats, channel c at
    // c * size; they are laid out once Finalize has run).
    std::vector<float> u, ubar, px, py;
    std::vector<float> f;            // known value, planar
    std::vector<float> radius;       // g at active nodes, else 0 (|p| <= radius); directional:
                                     // max(g_x, g_y)
    // Directional weights, at active nodes (else 0): the node's x and y weights, and the
    // ellipse |(p_x / g_x, p_y / g_y)| <= 1 written as p_x^2 ix + p_y^2 iy <= 1, with
    // ix = 1 / g_x^2 (0 where g_x = 0: p_x stays 0 there, its step being 0), iy alike.
    std::vector<float> wx, wy, ix, iy;
    std::vector<float> sx, sy;       // dual steps of the x / y differences (0: no edge)
    std::vector<float> shrink;       // Huber prox factor 1 / (1 + sigma alpha / g)
    std::vector<float> tau;          // primal step (0: fixed pixel, or a variable without any
                                     // weighted edge, which keeps its warm start: in the box)
    std::vector<float> lambda;       // data weight of known variables, else 0
    std::vector<float> c1, c2;       // data prox: u = v * c1 + c2 (c2 planar)
    std::vector<std::uint8_t> var;   // 1 = variable
    std::vector<std::uint8_t> node;  // 1 = active node (radius > 0), set by Finalize
    std::vector<std::uint8_t> edge;  // bit 0: the x difference exists (x + 1 < width),
                                     // bit 1: the y difference exists (y + 1 < height)
    // Scratch.
    std::vector<ColumnInterval> runs;  // variable runs of the component being appended
    std::vector<int> run_rows;         // its rows' first runs (one entry per row, plus one)
    std::vector<float> tmp;  // interleaved values while appending
    std::vector<double> dual_energy, dual_gap, primal_energy, primal_gap;  // per span
    std::vector<float> span_change;
    std::vector<float> pyr;  // push-pull pyramid values
    std::vector<std::uint8_t> pyr_w;

    void Clear();
    std::int64_t num_variables() const;
};

/// Appends the component with the given label whose variables lie in bbox (image coordinates):
/// values (unknowns from the warm start), radii, edge bits, box bounds and unit steps. Returns
/// false, appending nothing, when the component's boundary is constant in every channel; then
/// *constant receives that value per channel (the exact solution: energy 0).
bool AppendComponent(const BandInputs& in,
                     int label,
                     const cv::Rect& bbox,
                     bool push_pull,
                     Band* band,
                     float* constant);

/// Lays the appended components out for the kernels (planar channels, flat span lists) and sets
/// the steps: preconditioned (Pock-Chambolle 2011, alpha = 1, in the p = g q form) sigma =
/// g / (s n_var), tau = s / (sum of g over the edges at the pixel), or scalar sigma0 / s, tau0 s,
/// with s the component's step scale (s = scale_factor * its box range when step_scale is 0).
/// Directional weights (p_x = g_x q_x, p_y = g_y q_y, one dual step sigma_q per node so that the
/// prox stays a projection onto the unit ball of q): sigma_q = 1 / (s max(g_x n_x, g_y n_y))
/// preconditioned, sigma0 / (s radius^2) scalar, and the steps of p are g_x^2 sigma_q and
/// g_y^2 sigma_q; with g_x = g_y = g both reduce to the above.
/// Also derives the Huber shrink and the data-term prox factors. A band storing at least
/// parallel_min_pixels pixels runs its per-pixel passes in parallel.
void Finalize(float step_scale,
              float scale_factor,
              float tau0,
              float sigma0,
              float huber_alpha,
              float lambda,
              Band* band,
              std::int64_t parallel_min_pixels = std::numeric_limits<std::int64_t>::max());

/// The data-term prox factors of storage [i0, i1) from its steps and data weights (the primal
/// step of a known variable is u = v c1 + c2): c1 = 1 / (1 + tau lambda), c2 = tau lambda f c1.
/// Finalize sets them; call again after changing tau. Needs a band laid out with the data term.
void SetDataProx(Band* band, std::size_t i0, std::size_t i1);

/// Writes the band's variables into out (same type as the input image).
void WriteBack(const Band& band, cv::Mat* out);

/// Band-level difference operators with the solver's index arithmetic (for tests; one
/// channel): forward differences at every node of the dual spans (masked by the edge bits; 0
/// elsewhere), and the backward divergence at every pixel of the primal spans (0 elsewhere).
void BandGradient(const Band& band, const float* u, float* gx, float* gy);
void BandDivergence(const Band& band, const float* px, const float* py, float* div);

}  // namespace vantage::dibr_internal
