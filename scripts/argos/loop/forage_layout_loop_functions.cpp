#include "forage_layout_loop_functions.h"

#include <fstream>

void ForageLayoutLoopFunctions::Init(argos::TConfigurationNode& node) {
    CPFA_loop_functions::Init(node);  // its parameters, and a layout of its own
    argos::TConfigurationNode layout = argos::GetNode(node, "layout");
    std::string path, placed;
    argos::GetNodeAttributeOrDefault(layout, "file", path, std::string());
    argos::GetNodeAttributeOrDefault(layout, "placed", placed, std::string());
    argos::GetNodeAttribute(layout, "out", out_path_);
    if (!path.empty()) {
        ReadLayout(path);  // ours, in place of CPFA-ARGoS's
    } else {
        KeepLayout(placed);  // CPFA-ARGoS's own, written out for our world to replay
    }
}

void ForageLayoutLoopFunctions::KeepLayout(const std::string& placed) {
    total_ = FoodList.size();
    FoodItemCount = total_;
    NumDistributedFood = total_;
    currNumCollectedFood = 0;  // the base class never sets it
    if (placed.empty()) {
        return;
    }
    std::ofstream out(placed);
    out.precision(10);
    for (const auto& p : FoodList) {
        out << p.GetX() << " " << p.GetY() << "\n";
    }
}

void ForageLayoutLoopFunctions::ReadLayout(const std::string& path) {
    std::ifstream in(path);
    if (!in) {
        THROW_ARGOSEXCEPTION("cannot read the layout file " << path);
    }
    FoodList.clear();
    double x, y;
    while (in >> x >> y) {
        FoodList.push_back(argos::CVector2(x, y));
    }
    if (!in.eof()) {
        THROW_ARGOSEXCEPTION("layout file " << path << ": expected lines of \"x y\" in metres");
    }
    FoodColoringList.assign(FoodList.size(), argos::CColor::BLACK);
    total_ = FoodList.size();
    // the base class counts its run done at this many collected
    FoodItemCount = total_;
    NumDistributedFood = total_;
    currNumCollectedFood = 0;  // the base class never sets it
}

void ForageLayoutLoopFunctions::CountDeliveries() {
    // the controller counts each resource dropped in the nest; several may land in one tick
    while (counted_ < currNumCollectedFood) {
        delivery_s_.push_back(getSimTimeInSeconds());
        ++counted_;
    }
}

void ForageLayoutLoopFunctions::PostStep() {
    CPFA_loop_functions::PostStep();
    CountDeliveries();
}

bool ForageLayoutLoopFunctions::IsExperimentFinished() {
    // every resource delivered (the base class stops at the last pick-up), or the time limit
    return counted_ >= total_ || GetSpace().GetSimulationClock() >= MaxSimTime;
}

void ForageLayoutLoopFunctions::PostExperiment() {
    // (the base class also calls this at the last delivery, inside the controller's step)
    CountDeliveries();
    if (written_) {
        return;
    }
    written_ = true;
    std::ofstream out(out_path_);
    out.precision(10);
    out << "{\"resources\": " << total_ << ", \"sim_time_s\": " << getSimTimeInSeconds() << ", \"delivery_s\": [";
    for (size_t i = 0; i < delivery_s_.size(); ++i) {
        out << (i ? ", " : "") << delivery_s_[i];
    }
    out << "]}\n";
}

REGISTER_LOOP_FUNCTIONS(ForageLayoutLoopFunctions, "forage_layout_loop_functions")
