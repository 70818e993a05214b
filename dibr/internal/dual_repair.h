#pragma once
/// @file
/// A second dual for a band's primal-dual gap: the iterate's dual with the divergence left at
/// its free variables routed to fixed pixels along a spanning forest of weighted edges.
///
/// The gap P(u) - D(p) bounds P(u) - min P for any feasible p (|p| <= g). Its box terms charge
/// each free variable |div p| times the distance from u to the far bound of its component's box,
/// which for a component spanning the image is its whole depth range, while div p = 0 there at
/// the optimum. Late in a solve the primal energy is close to its minimum long before the
/// iterate's dual is (built-in 320x180 view 0: the energy within 1e-4 of the minimum at iteration
/// 200, the gap 2e-2), and half of the box terms sit on a few hundred variables. Moving the
/// divergence of a free variable along an edge to a neighbour changes only the dual of that
/// edge, and a fixed pixel's divergence costs nothing in the gap (its G* is linear), so the
/// divergence of every free variable can be routed to the fixed pixels along a spanning forest,
/// leaves first. The result is clamped back to |p| <= g, which puts some divergence back where
/// the routed flow met a saturated node. Nodes of small g saturate first, so the forest is
/// grown over the edges of large g first (it depends on the weights only: built once a solve).
///
/// The repaired dual is another feasible p: the gap taken at it is another upper bound of the
/// same P(u) - min P, and the smaller of the two is the certificate. The solver also repairs the
/// dual its primal iterate defines (p = g grad u / max(alpha, |grad u|)) and takes the smallest.
/// RepairDual works on whatever band->px and band->py hold.

#include <cstdint>
#include <vector>

#include "dibr/internal/band.h"

namespace vantage::dibr_internal {

/// The forest a band's dual is repaired along (built once per band by PrepareDualRepair,
/// reused at every repair of the band's solve) and the repair's scratch.
struct DualRepair {
    static constexpr int kNone = -1;
    // One edge of the forest: from a free variable (slot into the free variables) to its parent
    // (a free variable's slot, or kNone for a fixed pixel) over the dual node `node`'s x or y
    // difference; the child's divergence holds sign * p of that difference.
    struct Edge {
        int child, parent, node;
        bool y;
        float sign;
    };
    std::vector<int> vars;    // the free variables (tau > 0, no data term), by storage index
    std::vector<int> up;      // per free variable: the storage index of the node above, or kNone
                              // when that difference carries no weight
    std::vector<Edge> edges;  // in the order of reach (parents before children)
    bool prepared = false;

    // Scratch of PrepareDualRepair (kept for the next band's): storage index -> slot, and
    // per free variable its neighbours' slots (kNone: no weighted difference, kFixed: a fixed
    // pixel) and the tiers of those differences, left, right, up, down.
    static constexpr int kFixed = -2;
    struct Attach {
        int slot, dir;
    };
    std::vector<int> slot, nbr, order;
    std::vector<std::int8_t> tier, parent_dir;
    std::vector<Attach> pending[3];

    // Per repair: the routed residuals, and the dual values the repair overwrote.
    std::vector<float> residual;
    std::vector<float> undo;  // per edge: px, py of each channel at its node
};

/// Builds the graph of the band's free variables (band set up by Finalize).
void PrepareDualRepair(const Band& band, DualRepair* repair);

/// Repairs the band's dual in place (band->px, band->py), recording what it overwrote.
void RepairDual(Band* band, DualRepair* repair);

/// Puts back the dual RepairDual overwrote.
void UndoDualRepair(Band* band, DualRepair* repair);

}  // namespace vantage::dibr_internal
