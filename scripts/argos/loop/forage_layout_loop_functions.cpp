#include "forage_layout_loop_functions.h"

#include <algorithm>
#include <fstream>

#include <argos3/plugins/robots/foot-bot/simulator/footbot_entity.h>
#include <source/CPFA/CPFA_controller.h>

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
    food_before_ = FoodList;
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

void ForageLayoutLoopFunctions::Track(bool finishing) {
    const double now = getSimTimeInSeconds();
    std::vector<argos::CVector2> gone;  // picked up since the last look
    for (const auto& p : food_before_) {
        auto same = [&p](const argos::CVector2& q) { return q.GetX() == p.GetX() && q.GetY() == p.GetY(); };
        if (std::none_of(FoodList.begin(), FoodList.end(), same)) {
            gone.push_back(p);
        }
    }
    food_before_ = FoodList;
    argos::CSpace::TMapPerType& bots = GetSpace().GetEntitiesByType("foot-bot");
    for (auto& entry : bots) {
        argos::CFootBotEntity& bot = *argos::any_cast<argos::CFootBotEntity*>(entry.second);
        CPFA_controller& c = dynamic_cast<CPFA_controller&>(bot.GetControllableEntity().GetController());
        const size_t id = std::stoul(entry.first.substr(2));  // "fbN"
        if (id >= carried_.size()) {
            carried_.resize(id + 1);
        }
        Carried& k = carried_[id];
        const bool holding = c.IsHoldingFood();
        if (holding && !k.holding && !gone.empty()) {
            const argos::CVector3& at = bot.GetEmbodiedEntity().GetOriginAnchor().Position;
            const argos::CVector2 here(at.GetX(), at.GetY());
            auto nearer = [&here](const argos::CVector2& a, const argos::CVector2& b) {
                return (a - here).SquareLength() < (b - here).SquareLength();
            };
            auto it = std::min_element(gone.begin(), gone.end(), nearer);
            k.from = *it;
            k.picked_s = now;
            gone.erase(it);
        } else if (!holding && k.holding) {
            deliveries_.push_back({now, static_cast<double>(id), k.from.GetX(), k.from.GetY(), k.picked_s});
        }
        k.holding = holding;
    }
    // the base class ends the run at the last delivery inside the controller's step, which
    // counts it before it puts the resource down: the robot in the nest that still holds one
    while (finishing && deliveries_.size() < counted_) {
        Carried* last = nullptr;
        size_t who = 0;
        argos::Real nearest = 0.0;
        for (auto& entry : bots) {
            const size_t id = std::stoul(entry.first.substr(2));
            argos::CFootBotEntity& bot = *argos::any_cast<argos::CFootBotEntity*>(entry.second);
            const argos::CVector3& at = bot.GetEmbodiedEntity().GetOriginAnchor().Position;
            const argos::Real d = (argos::CVector2(at.GetX(), at.GetY()) - NestPosition).SquareLength();
            if (carried_[id].holding && (last == nullptr || d < nearest)) {
                last = &carried_[id];
                who = id;
                nearest = d;
            }
        }
        if (last == nullptr) {
            break;
        }
        deliveries_.push_back({now, static_cast<double>(who), last->from.GetX(), last->from.GetY(), last->picked_s});
        last->holding = false;
    }
}

void ForageLayoutLoopFunctions::PostStep() {
    CPFA_loop_functions::PostStep();
    CountDeliveries();
    Track(false);
}

bool ForageLayoutLoopFunctions::IsExperimentFinished() {
    // every resource delivered (the base class stops at the last pick-up), or the time limit
    return counted_ >= total_ || GetSpace().GetSimulationClock() >= MaxSimTime;
}

void ForageLayoutLoopFunctions::PostExperiment() {
    // (the base class also calls this at the last delivery, inside the controller's step)
    CountDeliveries();
    Track(true);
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
    std::sort(deliveries_.begin(), deliveries_.end());  // by time, then robot
    out << "], \"deliveries\": [";
    for (size_t i = 0; i < deliveries_.size(); ++i) {
        const auto& d = deliveries_[i];
        out << (i ? ", " : "") << "[" << d[0] << ", " << static_cast<int>(d[1]) << ", " << d[2] << ", " << d[3] << ", "
            << d[4] << "]";
    }
    out << "]}\n";
}

REGISTER_LOOP_FUNCTIONS(ForageLayoutLoopFunctions, "forage_layout_loop_functions")
