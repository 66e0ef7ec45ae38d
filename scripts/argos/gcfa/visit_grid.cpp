#include "visit_grid.h"

#include <algorithm>
#include <cmath>
#include <numeric>

VisitGrid::VisitGrid(double arena_m, double cell_m)
    : arena_m_(arena_m), cell_m_(cell_m), n_(static_cast<int>(std::ceil(arena_m / cell_m - 1e-9))) {
    visits_.assign(static_cast<size_t>(n_) * n_, 0);
    reservations_.assign(visits_.size(), 0);
}

VisitGrid::Cell VisitGrid::CellOf(double x, double y) const {
    const double h = arena_m_ / 2;
    auto index = [&](double v) { return std::min(std::max(static_cast<int>(std::floor((v + h) / cell_m_)), 0), n_ - 1); };
    return {index(x), index(y)};
}

void VisitGrid::AddVisit(double x, double y) { ++visits_[Index(CellOf(x, y))]; }

long VisitGrid::Visits() const { return std::accumulate(visits_.begin(), visits_.end(), 0L); }

long VisitGrid::Reservations() const { return std::accumulate(reservations_.begin(), reservations_.end(), 0L); }

VisitGrid::Cell VisitGrid::LeastVisitedBlock(int side, const std::function<size_t(size_t)>& pick) const {
    side = std::min(side, n_);
    // summed-area table: O(n^2) for every block's sum
    std::vector<long> sat(static_cast<size_t>(n_ + 1) * (n_ + 1), 0);
    auto at = [&](int i, int j) -> long& { return sat[static_cast<size_t>(i) * (n_ + 1) + j]; };
    for (int i = 0; i < n_; ++i) {
        for (int j = 0; j < n_; ++j) {
            at(i + 1, j + 1) = Count({i, j}) + at(i, j + 1) + at(i + 1, j) - at(i, j);
        }
    }
    long best = -1;
    std::vector<Cell> ties;
    for (int lx = 0; lx + side <= n_; ++lx) {
        for (int ly = 0; ly + side <= n_; ++ly) {
            long sum = at(lx + side, ly + side) - at(lx, ly + side) - at(lx + side, ly) + at(lx, ly);
            if (best < 0 || sum < best) {
                best = sum;
                ties.clear();
            }
            if (sum == best) {
                ties.push_back({lx, ly});
            }
        }
    }
    const Cell lower_left = ties[pick(ties.size())];
    return {lower_left.first + side / 2, lower_left.second + side / 2};
}

std::vector<double> VisitGrid::Bounds(Cell c, double half) const {
    const double x0 = -arena_m_ / 2 + c.first * cell_m_, y0 = -arena_m_ / 2 + c.second * cell_m_;
    return {std::max(x0, -half), std::max(y0, -half), std::min(x0 + cell_m_, half), std::min(y0 + cell_m_, half)};
}

std::vector<VisitGrid::Cell> BlockOrder(VisitGrid::Cell centre, int side, int n) {
    std::vector<VisitGrid::Cell> offsets;
    if (side == 3) {
        offsets = {{0, 0}, {1, 0}, {1, 1}, {0, 1}, {-1, 1}, {-1, 0}, {-1, -1}, {0, -1}, {1, -1}};
    } else {
        offsets = {{0, 0}};
        for (int r = 1; r <= side / 2; ++r) {
            std::vector<VisitGrid::Cell> ring;
            for (int dx = -r; dx <= r; ++dx) {
                for (int dy = -r; dy <= r; ++dy) {
                    if (std::max(std::abs(dx), std::abs(dy)) == r) {
                        ring.push_back({dx, dy});
                    }
                }
            }
            auto angle = [](const VisitGrid::Cell& d) {
                const double a = std::atan2(d.second, d.first);
                return a < 0 ? a + 2 * M_PI : a;
            };
            std::stable_sort(ring.begin(), ring.end(), [&](const VisitGrid::Cell& a, const VisitGrid::Cell& b) {
                return angle(a) < angle(b);
            });
            offsets.insert(offsets.end(), ring.begin(), ring.end());
        }
    }
    std::vector<VisitGrid::Cell> cells;
    for (const auto& d : offsets) {
        const int ix = centre.first + d.first, iy = centre.second + d.second;
        if (ix >= 0 && ix < n && iy >= 0 && iy < n) {
            cells.push_back({ix, iy});
        }
    }
    return cells;
}
