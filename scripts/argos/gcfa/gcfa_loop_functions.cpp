#include "gcfa_loop_functions.h"

#include <cmath>
#include <fstream>

#include <argos3/plugins/robots/foot-bot/simulator/footbot_entity.h>

#include "gcfa_controller.h"

void GcfaLoopFunctions::Init(argos::TConfigurationNode& node) {
    ForageLayoutLoopFunctions::Init(node);
    argos::TConfigurationNode gcfa = argos::GetNode(node, "gcfa");
    argos::Real cell_m = 1.0;
    argos::GetNodeAttribute(gcfa, "cell_m", cell_m);
    argos::GetNodeAttribute(gcfa, "block_cells", block_cells_);
    argos::GetNodeAttribute(gcfa, "reserve_block", reserve_);
    argos::GetNodeAttributeOrDefault(gcfa, "out", grid_out_, std::string());
    grid_.reset(new VisitGrid(GetSpace().GetArenaSize().GetX(), cell_m));
    // the server's own generator, apart from every robot's
    server_rng_ = argos::CRandom::CreateRNG("argos");
}

void GcfaLoopFunctions::Upload(const std::vector<argos::CVector2>& visits) {
    for (const auto& v : visits) {
        grid_->AddVisit(v.GetX(), v.GetY());
    }
}

VisitGrid::Cell GcfaLoopFunctions::AssignBlock() {
    auto pick = [this](size_t k) {
        return static_cast<size_t>(server_rng_->Uniform(argos::CRange<argos::UInt32>(0, static_cast<argos::UInt32>(k))));
    };
    const VisitGrid::Cell centre = grid_->LeastVisitedBlock(block_cells_, pick);
    if (reserve_) {
        grid_->Reserve(centre);  // so that robots leaving together spread out
    }
    Count("blocks");
    return centre;
}

void GcfaLoopFunctions::LayPheromone(const argos::CVector2& site, argos::Real time_s) {
    // CPFA-ARGoS's pheromone: weight 1 at time_s, decaying at its rate (the trail only draws)
    PheromoneList.push_back(Pheromone(site, {site, NestPosition}, time_s, RateOfPheromoneDecay));
    Count("laid");
}

void GcfaLoopFunctions::PostStep() {
    ForageLayoutLoopFunctions::PostStep();
    // one sample a simulated second, after the step, as our world's
    const auto per_s = static_cast<argos::UInt32>(std::lround(argos::CPhysicsEngine::GetInverseSimulationClockTick()));
    const bool sample = GetSpace().GetSimulationClock() % per_s == 0;
    const argos::Real half = GetSpace().GetArenaSize().GetX() / 2;
    for (auto& entry : GetSpace().GetEntitiesByType("foot-bot")) {
        argos::CFootBotEntity& bot = *argos::any_cast<argos::CFootBotEntity*>(entry.second);
        GcfaController& c = dynamic_cast<GcfaController&>(bot.GetControllableEntity().GetController());
        const size_t id = std::stoul(entry.first.substr(2));  // "fbN"
        time_use_.See(id, c.Phase(), c.IsHoldingFood());
        if (sample) {
            const argos::CVector3& at = bot.GetEmbodiedEntity().GetOriginAnchor().Position;
            time_use_.Sample(id, at.GetX(), at.GetY(), half, ForageRangeX.GetMax());
        }
    }
}

void GcfaLoopFunctions::PostExperiment() {
    ForageLayoutLoopFunctions::PostExperiment();
    if (grid_out_.empty()) {
        return;
    }
    std::ofstream out(grid_out_);
    out << "{\"n\": " << grid_->n() << ", \"visits\": " << grid_->Visits() << ", \"reservations\": " << grid_->Reservations();
    for (const auto& c : counters_) {
        out << ", \"" << c.first << "\": " << c.second;
    }
    long avoids = 0;
    for (auto& entry : GetSpace().GetEntitiesByType("foot-bot")) {
        argos::CFootBotEntity& bot = *argos::any_cast<argos::CFootBotEntity*>(entry.second);
        avoids += dynamic_cast<GcfaController&>(bot.GetControllableEntity().GetController()).Avoids();
    }
    out << ", \"time_use\": ";
    time_use_.Write(out, avoids);
    out << ", \"visits_by_cell\": [";
    for (int ix = 0; ix < grid_->n(); ++ix) {  // x-major, as our records' final_visits
        for (int iy = 0; iy < grid_->n(); ++iy) {
            out << (ix || iy ? ", " : "") << grid_->CellVisits({ix, iy});
        }
    }
    out << "]}\n";
}

REGISTER_LOOP_FUNCTIONS(GcfaLoopFunctions, "gcfa_loop_functions")
