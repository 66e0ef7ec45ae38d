// GCFA as an ARGoS controller (scripts/argos/README.md): CPFA-ARGoS's controller with the
// visitation grid added as docs/model.md states GCFA. The robot logs its position every
// log_interval_s of searching (at most queue_max, oldest dropped), uploads the log in the
// nest, and when it has no site fidelity and no pheromone to follow it goes to the block
// the loop functions (the server) assign: the block's cells centre first, then
// counter-clockwise, in each a random point and the spiral of 8 points around it, then
// CPFA's uninformed walk. With grid="false" it is CPFA-ARGoS's CPFA, with the gates of Ps
// and Pr and the informed turn as parameters so that the paper's set runs too.
#ifndef FORAGE_GCFA_CONTROLLER_H
#define FORAGE_GCFA_CONTROLLER_H

// Everything CPFA_controller.h includes comes first, so that the access change below
// reaches CPFA-ARGoS's own two classes only.
#include <argos3/core/simulator/entity/floor_entity.h>
#include <argos3/core/simulator/loop_functions.h>
#include <argos3/plugins/robots/foot-bot/simulator/footbot_entity.h>
#include <source/Base/BaseController.h>
#include <source/Base/Pheromone.h>

#include <deque>
#include <map>
#include <string>
#include <vector>

// CPFA_controller keeps its state and its generator private. This controller extends that
// state machine, and drawing from the generator CPFA-ARGoS draws from, in the same order,
// is what makes it, with the grid off, CPFA-ARGoS tick for tick (a check in the README).
#define private protected
#include <source/CPFA/CPFA_controller.h>
#undef private

#include "gcfa_loop_functions.h"

class GcfaController : public CPFA_controller {
public:
    void Init(argos::TConfigurationNode& node) override;
    void ControlStep() override;
    void Reset() override;
    // what our world's time use names this robot's phase (time_use.h), and its avoidance
    // manoeuvres begun
    std::string Phase() const;
    long Avoids() const { return collision_counter; }

private:
    bool AtGate(size_t period) { return SimulationTick() % period == 0; }
    void Depart();
    void Search();
    void SearchGate();
    void Return();
    void GiveUp();
    void StartSearch();
    void UninformedStep(bool normalize);
    void InformedStep();
    void FirstDecision();
    void DepartToBlock(VisitGrid::Cell centre);
    bool NextCell();
    void NextInBlock();
    void LogVisit();
    bool AtSpiralPoint() { return (GetPosition() - GetTarget()).Length() < spiral_arrival_m_; }

    GcfaLoopFunctions* server_ = nullptr;
    // parameters (<gcfa> in the controller's params)
    bool grid_ = true;
    size_t queue_max_ = 20;
    size_t log_ticks_ = 400, search_gate_ = 8, switch_gate_ = 8, give_up_gate_ = 8;
    argos::Real spiral_radius_m_ = 0.5, spiral_arrival_m_ = 0.224;
    bool spiral_give_up_ = true;
    bool looping_turn_ = false;  // the paper's informed turn, not CPFA-ARGoS's spread
    // state
    bool starting_ = true;  // time 0: on its way to the nest centre
    std::deque<argos::CVector2> queue_;
    size_t searched_ticks_ = 0, search_since_ = 0;
    bool to_block_ = false, in_block_ = false;
    std::vector<VisitGrid::Cell> cells_;
    std::vector<argos::CVector2> points_;
};

#endif
