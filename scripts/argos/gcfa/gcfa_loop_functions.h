// The loop functions of a GCFA run in ARGoS (scripts/argos/README.md): our layout loop
// functions (the resources from a layout file, every delivery timed) playing GCFA's server
// too. A robot in the nest uploads its logged positions and asks for a block; the grid and
// the block choice live here, as on our central server. They also give the GCFA controller
// what CPFA-ARGoS's loop functions keep for their friend, the CPFA controller.
#ifndef FORAGE_GCFA_LOOP_FUNCTIONS_H
#define FORAGE_GCFA_LOOP_FUNCTIONS_H

#include <forage_layout_loop_functions.h>

#include <map>
#include <memory>
#include <string>
#include <vector>

#include "time_use.h"
#include "visit_grid.h"

class GcfaLoopFunctions : public ForageLayoutLoopFunctions {
public:
    void Init(argos::TConfigurationNode& node) override;
    void PostStep() override;
    void PostExperiment() override;

    // the server: a robot's logged positions, each +1 on its cell, then (uninformed) a block
    void Upload(const std::vector<argos::CVector2>& visits);
    VisitGrid::Cell AssignBlock();
    const VisitGrid& Grid() const { return *grid_; }
    int BlockCells() const { return block_cells_; }

    // what the controller needs of CPFA-ARGoS's loop functions
    argos::CVector2 Nest() const { return NestPosition; }
    argos::Real Ps() const { return ProbabilityOfSwitchingToSearching; }
    argos::Real Pr() const { return ProbabilityOfReturningToNest; }
    argos::Real UninformedSigma() const { return UninformedSearchVariation.GetValue(); }
    argos::Real InformedDecay() const { return RateOfInformedSearchDecay; }
    argos::Real FidelityRate() const { return RateOfSiteFidelity; }
    argos::Real LayRate() const { return RateOfLayingPheromone; }
    std::vector<Pheromone>& Pheromones() { return PheromoneList; }
    void LayPheromone(const argos::CVector2& site, argos::Real time_s);
    void Deliver() { ++currNumCollectedFood; }
    // what the robots did, by our records' counter names where ours has one
    void Count(const std::string& what) { ++counters_[what]; }

private:
    std::unique_ptr<VisitGrid> grid_;
    argos::CRandom::CRNG* server_rng_ = nullptr;
    int block_cells_ = 3;
    bool reserve_ = true;
    std::string grid_out_;
    std::map<std::string, long> counters_;
    TimeUse time_use_;
};

#endif
