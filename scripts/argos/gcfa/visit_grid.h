// GCFA's visitation grid, the server's side of the algorithm (docs/model.md, "GCFA"):
// n x n counters over the arena, uploaded visits and block reservations kept apart, and
// the choice of the least-visited block. Plain C++: the loop functions own one and give
// it ARGoS's generator for the tie-break.
#ifndef FORAGE_VISIT_GRID_H
#define FORAGE_VISIT_GRID_H

#include <cstddef>
#include <functional>
#include <utility>
#include <vector>

class VisitGrid {
public:
    using Cell = std::pair<int, int>;  // (ix, iy), ix along x from the arena's west edge

    VisitGrid(double arena_m, double cell_m);

    int n() const { return n_; }
    double cell_m() const { return cell_m_; }
    // the cell holding (x, y); points on the far wall belong to the last cell
    Cell CellOf(double x, double y) const;
    void AddVisit(double x, double y);
    void Reserve(Cell c) { ++reservations_[Index(c)]; }
    long Count(Cell c) const { return visits_[Index(c)] + reservations_[Index(c)]; }
    long CellVisits(Cell c) const { return visits_[Index(c)]; }
    long Visits() const;
    long Reservations() const;
    // the centre of a side x side block inside the grid with the fewest counts; among
    // ties (in x-major order) the one pick(k) chooses, pick(k) uniform in [0, k)
    Cell LeastVisitedBlock(int side, const std::function<size_t(size_t)>& pick) const;
    // the cell's rectangle clipped to [-half, half]^2: x0, y0, x1, y1
    std::vector<double> Bounds(Cell c, double half) const;

private:
    size_t Index(Cell c) const { return static_cast<size_t>(c.first) * n_ + c.second; }

    double arena_m_, cell_m_;
    int n_;
    std::vector<long> visits_, reservations_;
};

// The block's cells in GCFA's fixed order, counter-clockwise from the centre: centre, E,
// NE, N, NW, W, SW, S, SE (side 3); larger blocks ring by ring, each ring counter-clockwise
// from east. Cells outside the grid are left out.
std::vector<VisitGrid::Cell> BlockOrder(VisitGrid::Cell centre, int side, int n);

#endif
