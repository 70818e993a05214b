#include "dibr/internal/dual_repair.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace vantage::dibr_internal {
namespace {

// Directions of a free variable's edges, as indexed in DualRepair::nbr: the opposite of d is
// d ^ 1.
constexpr int kLeft = 0, kRight = 1, kUp = 2, kDown = 3;

// Tiers of the forest by the weight g of an edge's node: at least kTierWeight[0], at least
// kTierWeight[1], any. Measured in a full-image prototype on the `bench restore` cases,
// iterations to the 1e-3 gap (fixed steps; the iterate's own gap: 360, 960, 300, 380 on built-in
// 320x180 view 0, 640x480 view 0, Replica frame 0, teddy): tiers by g 240, 540, 160, 280; a
// forest rebuilt at every repair with tiers by |p| / g (0.5, 0.9, any) 220, 560, 160, 340, and
// with its routing run twice 200, 540, 120, 300, at twice to four times the cost.
constexpr float kTierWeight[2] = {0.5f, 0.1f};
constexpr int kTiers = 3;

}  // namespace

void PrepareDualRepair(const Band& b, DualRepair* r) {
    constexpr int kNone = DualRepair::kNone, kFixed = DualRepair::kFixed;
    const std::size_t n = static_cast<std::size_t>(b.size);
    const float* tau = b.tau.data();
    const float* lam = b.lambda.data();
    const float* sx = b.sx.data();
    const float* sy = b.sy.data();
    // The weights of the x and y differences (directional: their own, else the node's g).
    const float* gx = b.directional ? b.wx.data() : b.radius.data();
    const float* gy = b.directional ? b.wy.data() : b.radius.data();
    const auto tier_of = [&](float g) {  // branch-free: the weights vary pixel to pixel
        return static_cast<std::int8_t>(int(g < kTierWeight[0]) + int(g < kTierWeight[1]));
    };
    // The free variables (tau > 0 only at variables; the primal spans hold each once), by
    // storage index, and the pixel above each.
    std::vector<int>& slot = r->slot;
    slot.assign(n, kNone);
    const std::size_t max_vars = static_cast<std::size_t>(b.num_variables());
    r->vars.resize(max_vars);
    r->up.resize(max_vars);
    int nv = 0;
    for (const PrimalSpan& sp : b.primal) {
        for (int i = sp.i0; i < sp.i1; ++i) {
            if (!(tau[i] > 0.f) || lam[i] != 0.f || slot[i] != kNone) continue;
            slot[i] = nv;
            r->vars[nv] = i;
            r->up[nv] = i + sp.up;
            ++nv;
        }
    }
    r->vars.resize(static_cast<std::size_t>(nv));
    r->up.resize(static_cast<std::size_t>(nv));
    // Neighbours (slots, kFixed, or kNone where the difference carries no weight: sx, sy > 0
    // exactly where it exists at an active node with g > 0) and their differences' tiers; the
    // node of each difference is i - 1, i, up, i. A variable's neighbour below is the variable
    // whose neighbour above it is (rows come in order), else a fixed pixel where its own y
    // difference is weighted.
    std::vector<int>& nbr = r->nbr;
    std::vector<std::int8_t>& tier = r->tier;
    nbr.resize(4 * static_cast<std::size_t>(nv));
    tier.resize(4 * static_cast<std::size_t>(nv));
    const auto neighbour = [&](int j) { return slot[j] != kNone ? slot[j] : kFixed; };
    for (int s = 0; s < nv; ++s) {
        const int i = r->vars[s];
        int& up = r->up[s];
        int* nb = &nbr[4 * static_cast<std::size_t>(s)];
        std::int8_t* t = &tier[4 * static_cast<std::size_t>(s)];
        nb[kLeft] = sx[i - 1] > 0.f ? neighbour(i - 1) : kNone;
        nb[kRight] = sx[i] > 0.f ? neighbour(i + 1) : kNone;
        nb[kDown] = sy[i] > 0.f ? kFixed : kNone;
        if (sy[up] > 0.f) {
            nb[kUp] = neighbour(up);
            if (nb[kUp] >= 0) nbr[4 * static_cast<std::size_t>(nb[kUp]) + kDown] = s;
            t[kUp] = tier_of(gy[up]);
        } else {
            nb[kUp] = kNone;
            up = kNone;
            t[kUp] = 2;
        }
        t[kLeft] = tier_of(gx[i - 1]);
        t[kRight] = tier_of(gx[i]);
        t[kDown] = tier_of(gy[i]);
    }
    // Breadth first from the fixed pixels, tier by tier: a variable is reached over an edge of
    // the lowest tier that reaches it, and within a tier by the fewest edges. Each edge is
    // looked at once from either end.
    auto& pending = r->pending;
    for (auto& p : pending) p.clear();
    std::vector<std::int8_t>& parent_dir = r->parent_dir;
    parent_dir.assign(static_cast<std::size_t>(nv), -1);
    std::vector<int>& order = r->order;
    order.clear();
    for (int s = 0; s < nv; ++s) {  // edges to fixed pixels
        const int* nb = &nbr[4 * static_cast<std::size_t>(s)];
        for (int d = 0; d < 4; ++d) {
            if (nb[d] == kFixed)
                pending[tier[4 * static_cast<std::size_t>(s) + d]].push_back({s, d});
        }
    }
    for (int t = 0; t < kTiers; ++t) {
        std::size_t q = order.size();
        for (const DualRepair::Attach& a : pending[t]) {
            if (parent_dir[a.slot] >= 0) continue;
            parent_dir[a.slot] = static_cast<std::int8_t>(a.dir);
            order.push_back(a.slot);
        }
        for (; q < order.size(); ++q) {
            const int s = order[q];
            const int* nb = &nbr[4 * static_cast<std::size_t>(s)];
            for (int d = 0; d < 4; ++d) {
                const int v = nb[d];
                if (v < 0 || parent_dir[v] >= 0) continue;
                const int et = tier[4 * static_cast<std::size_t>(s) + d];
                if (et <= t) {
                    parent_dir[v] = static_cast<std::int8_t>(d ^ 1);
                    order.push_back(v);
                } else {
                    pending[et].push_back({v, d ^ 1});
                }
            }
        }
    }
    r->edges.resize(order.size());
    for (std::size_t q = 0; q < order.size(); ++q) {
        const int s = order[q];
        const int d = parent_dir[s];
        const int i = r->vars[s];
        const int parent = nbr[4 * static_cast<std::size_t>(s) + d];
        // The child's divergence holds +p of its own node's differences (right, down) and -p
        // of the others (left, up).
        r->edges[q] = {s, parent == kFixed ? kNone : parent,
                       d == kLeft ? i - 1
                       : d == kUp ? r->up[s]
                                  : i,
                       d == kUp || d == kDown, (d == kRight || d == kDown) ? 1.f : -1.f};
    }
    r->prepared = true;
}

void RepairDual(Band* band, DualRepair* r) {
    Band& b = *band;
    const std::size_t n = static_cast<std::size_t>(b.size);
    const int C = b.channels;
    const std::size_t nv = r->vars.size();
    float* px = b.px.data();
    float* py = b.py.data();
    const float* rad = b.radius.data();
    // The divergence at each free variable (the differences that carry no weight hold p = 0).
    r->residual.resize(nv * C);
    for (std::size_t s = 0; s < nv; ++s) {
        const int i = r->vars[s];
        const int up = r->up[s];
        for (int c = 0; c < C; ++c) {
            const float* x = px + c * n;
            const float* y = py + c * n;
            float w = x[i] - x[i - 1] + y[i];
            if (up != DualRepair::kNone) w -= y[up];
            r->residual[s * C + c] = w;
        }
    }
    // What the routing and the clamp overwrite: the forest's nodes.
    r->undo.resize(r->edges.size() * 2 * C);
    for (std::size_t e = 0; e < r->edges.size(); ++e) {
        const int node = r->edges[e].node;
        for (int c = 0; c < C; ++c) {
            r->undo[(e * C + c) * 2] = px[c * n + node];
            r->undo[(e * C + c) * 2 + 1] = py[c * n + node];
        }
    }
    // Leaves first: the edge to the parent takes the variable's divergence (and its subtree's),
    // which moves to the parent; a fixed pixel absorbs it.
    for (std::size_t e = r->edges.size(); e-- > 0;) {
        const DualRepair::Edge& ed = r->edges[e];
        float* p = (ed.y ? py : px) + ed.node;
        for (int c = 0; c < C; ++c) {
            const float w = r->residual[static_cast<std::size_t>(ed.child) * C + c];
            p[c * n] -= ed.sign * w;
            if (ed.parent != DualRepair::kNone)
                r->residual[static_cast<std::size_t>(ed.parent) * C + c] += w;
        }
    }
    // Back onto |p| <= g (as the dual step projects; directional: the node's ellipse) at the
    // nodes the routing changed.
    const bool dir = b.directional;
    for (const DualRepair::Edge& ed : r->edges) {
        const int node = ed.node;
        const float wx = dir ? b.ix[node] : 1.f, wy = dir ? b.iy[node] : 1.f;
        float n2 = 0.f;
        for (int c = 0; c < C; ++c) {
            const float x = px[c * n + node], y = py[c * n + node];
            n2 += dir ? x * x * wx + y * y * wy : x * x + y * y;
        }
        const float g = dir ? 1.f : rad[node];  // (directional: the ellipse's own scale)
        if (!(n2 > g * g)) continue;
        const float k = g / std::max(std::max(g, std::sqrt(n2)), std::numeric_limits<float>::min());
        for (int c = 0; c < C; ++c) {
            px[c * n + node] *= k;
            py[c * n + node] *= k;
        }
    }
}

void UndoDualRepair(Band* band, DualRepair* r) {
    const std::size_t n = static_cast<std::size_t>(band->size);
    const int C = band->channels;
    float* px = band->px.data();
    float* py = band->py.data();
    // Latest first, so that a node that is the node of two edges gets its first value back.
    for (std::size_t e = r->edges.size(); e-- > 0;) {
        const int node = r->edges[e].node;
        for (int c = 0; c < C; ++c) {
            px[c * n + node] = r->undo[(e * C + c) * 2];
            py[c * n + node] = r->undo[(e * C + c) * 2 + 1];
        }
    }
}

}  // namespace vantage::dibr_internal
