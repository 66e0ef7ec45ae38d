#include "time_use.h"

#include <algorithm>
#include <cmath>

namespace {
const double EDGE_M = 1.0;
bool IsSearch(const std::string& phase) { return phase == "spiral" || phase == "searching"; }
}  // namespace

void TimeUse::See(size_t id, const std::string& phase, bool holding) {
    if (id >= robots_.size()) {
        robots_.resize(id + 1);
    }
    Robot& r = robots_[id];
    if (holding && !r.holding) {  // a find, in the phase it was made in
        counts_["finds." + (r.phase.empty() ? std::string("none") : r.phase)] += 1;
    }
    r.holding = holding;
    if (phase == r.phase) {
        return;
    }
    if (phase == "returning" && IsSearch(r.phase)) {
        counts_["give_ups." + r.phase] += 1;
    } else if (r.phase == "to_block" && phase == "spiral") {
        counts_["blocks_reached"] += 1;
    } else if (r.phase == "spiral" && phase == "searching") {
        counts_["blocks_finished"] += 1;
    }
    r.phase = phase;
}

void TimeUse::Sample(size_t id, double x, double y, double half, double forage_half) {
    const std::string& name = robots_[id].phase.empty() ? std::string("none") : robots_[id].phase;
    const double far = std::max(std::abs(x), std::abs(y));
    counts_["use." + name + "_s"] += 1;
    if (far > half - EDGE_M) {
        counts_["use.edge." + name + "_s"] += 1;
    }
    counts_["use.outside_s"] += far > forage_half ? 1 : 0;
}

void TimeUse::Write(std::ostream& out, long avoids) const {
    out << "{\"avoids\": " << avoids;
    for (const auto& c : counts_) {
        out << ", \"" << c.first << "\": " << c.second;
    }
    out << "}";
}
