#include "gcfa_controller.h"

#include <algorithm>
#include <cmath>

using argos::CRadians;
using argos::CRange;
using argos::CVector2;
using argos::Real;

void GcfaController::Init(argos::TConfigurationNode& node) {
    CPFA_controller::Init(node);
    argos::TConfigurationNode g = argos::GetNode(node, "gcfa");
    Real log_s = 25, switch_s = 0.5, give_up_s = 0.5;
    std::string turn;
    argos::GetNodeAttribute(g, "grid", grid_);
    argos::GetNodeAttribute(g, "queue_max", queue_max_);
    argos::GetNodeAttribute(g, "log_interval_s", log_s);
    argos::GetNodeAttribute(g, "spiral_radius_m", spiral_radius_m_);
    argos::GetNodeAttribute(g, "spiral_give_up", spiral_give_up_);
    argos::GetNodeAttribute(g, "spiral_arrival_m", spiral_arrival_m_);
    argos::GetNodeAttribute(g, "switch_gate_s", switch_s);
    argos::GetNodeAttribute(g, "give_up_gate_s", give_up_s);
    argos::GetNodeAttribute(g, "informed_turn", turn);
    if (turn != "looping" && turn != "spread") {
        THROW_ARGOSEXCEPTION("informed_turn must be looping or spread, not " << turn);
    }
    looping_turn_ = turn == "looping";
    const Real tps = SimulationTicksPerSecond();
    auto ticks = [tps](Real s) { return std::max<size_t>(1, static_cast<size_t>(std::lround(s * tps))); };
    search_gate_ = ticks(0.5);  // CPFA-ARGoS: SimulationTicksPerSecond() / 2
    switch_gate_ = ticks(switch_s);
    give_up_gate_ = ticks(give_up_s);
    log_ticks_ = ticks(log_s);
    server_ = &dynamic_cast<GcfaLoopFunctions&>(argos::CSimulator::GetInstance().GetLoopFunctions());
}

void GcfaController::Reset() {
    CPFA_controller::Reset();
    starting_ = true;
    queue_.clear();
    searched_ticks_ = search_since_ = 0;
    to_block_ = in_block_ = false;
    cells_.clear();
    points_.clear();
}

void GcfaController::ControlStep() {
    switch (CPFA_state) {
        case DEPARTING:
            SetIsHeadingToNest(false);
            Depart();
            break;
        case SEARCHING:
            SetIsHeadingToNest(false);
            Search();
            break;
        case RETURNING:
            SetIsHeadingToNest(true);
            Return();
            break;
        case SURVEYING:
            SetIsHeadingToNest(false);
            Surveying();  // CPFA-ARGoS's: face five headings, then RETURNING
            break;
    }
    Move();
}

std::string GcfaController::Phase() const {
    switch (CPFA_state) {
        case DEPARTING:
            return to_block_ ? "to_block" : "departing";
        case SEARCHING:
            return in_block_ ? "spiral" : "searching";
        case RETURNING:
            return "returning";
        case SURVEYING:
            return "surveying";
    }
    return "none";
}

// -- departing ------------------------------------------------------------------------
void GcfaController::Depart() {
    const Real distance = (GetPosition() - GetTarget()).Length();
    const Real random = RNG->Uniform(CRange<Real>(0.0, 1.0));  // drawn every tick, as CPFA-ARGoS does
    if (to_block_) {  // Ps does not apply on the way to a block
        if (AtSpiralPoint()) {
            to_block_ = false;
            in_block_ = true;
            StartSearch();
            NextInBlock();
        }
        return;
    }
    if (AtGate(search_gate_) && !isInformed) {
        if (starting_) {  // CPFA-ARGoS's start: the nest centre first
            if (AtGate(switch_gate_) && distance < TargetDistanceTolerance) {
                starting_ = false;
                FirstDecision();
            }
        } else if (AtGate(switch_gate_) && random < server_->Ps() && GetTarget() != CVector2(0, 0)) {
            Stop();
            StartSearch();
            UninformedStep(true);
        } else if (distance < TargetDistanceTolerance) {
            SetRandomSearchLocation();
        }
    }
    if (isInformed && distance < TargetDistanceTolerance) {
        StartSearch();
        if (isUsingSiteFidelity) {
            isUsingSiteFidelity = false;
            SetFidelityList();
        }
    }
}

void GcfaController::FirstDecision() {
    // CPFA-ARGoS goes to a wall point from the centre; GCFA makes the nest decision there
    // (nothing found yet, so a pheromone if one exists, else a block)
    if (!grid_) {
        SetRandomSearchLocation();
    } else if (SetTargetPheromone()) {
        isInformed = true;
        server_->Count("waypoints");
    } else {
        DepartToBlock(server_->AssignBlock());
    }
}

void GcfaController::StartSearch() {
    SearchTime = 0;
    CPFA_state = SEARCHING;
    search_since_ = SimulationTick();
}

// -- searching ------------------------------------------------------------------------
void GcfaController::Search() {
    if (AtGate(search_gate_)) {
        SearchGate();
    }
    if (CPFA_state == SEARCHING && in_block_ && AtSpiralPoint()) {  // spiral points any tick
        NextInBlock();
    }
}

void GcfaController::SearchGate() {
    SetHoldingFood();  // CPFA-ARGoS's sensing: a find turns to SURVEYING, towards the nest
    if (isHoldingFood) {
        server_->Count(in_block_ ? "finds_in_block" : "finds_walking");
        in_block_ = false;
        return;
    }
    LogVisit();
    const Real random = RNG->Uniform(CRange<Real>(0.0, 1.0));
    if (in_block_) {
        if (spiral_give_up_ && AtGate(give_up_gate_) && random < server_->Pr()) {
            GiveUp();
        }
        return;
    }
    // CPFA-ARGoS compares the squared distance with the tolerance: within 0.224 m
    if ((GetPosition() - GetTarget()).SquareLength() >= TargetDistanceTolerance) {
        return;
    }
    if (AtGate(give_up_gate_) && random < server_->Pr()) {
        GiveUp();
    } else if (!isInformed) {
        UninformedStep(false);
    } else {
        SetIsHeadingToNest(false);
        if (IsAtTarget()) {
            InformedStep();
        }
    }
}

void GcfaController::UninformedStep(bool normalize) {
    // (CPFA-ARGoS normalizes both angles when it starts a search from departing, not after)
    CRadians turn(RNG->Gaussian(server_->UninformedSigma()));
    CRadians heading = GetHeading();
    if (normalize) {
        turn.UnsignedNormalize();
        heading.UnsignedNormalize();
    }
    SetIsHeadingToNest(false);
    SetTarget(CVector2(SearchStepSize, turn + heading) + GetPosition());
}

void GcfaController::InformedStep() {
    const Real t = SearchTime++;
    const Real sigma = server_->UninformedSigma(), decay = server_->InformedDecay();
    const Real pi = CRadians::PI.GetValue(), two_pi = CRadians::TWO_PI.GetValue();
    CRadians turn;
    if (looping_turn_) {  // the paper's code base: the mean turn sweeps from a full circle down
        const Real w = RNG->Gaussian(sigma);
        turn = CRadians(w + (two_pi - w) * std::exp(-decay * t)).SignedNormalize();
    } else {  // CPFA-ARGoS: a spread narrowing to the uninformed walk
        const Real spread = GetExponentialDecay(2.0 * two_pi - sigma, t, decay) + sigma;
        turn = CRadians(GetBound(RNG->Gaussian(spread), -pi, pi));
    }
    SetTarget(CVector2(SearchStepSize, GetHeading() + turn) + GetPosition());
}

void GcfaController::GiveUp() {
    server_->Count(in_block_ ? "give_ups_in_block" : "give_ups_walking");
    SetFidelityList();
    TrailToShare.clear();
    SetIsHeadingToNest(true);
    SetTarget(server_->Nest());
    isGivingUpSearch = true;
    isUsingSiteFidelity = false;
    updateFidelity = false;  // no site fidelity and no pheromone laid; a waypoint may still be followed
    in_block_ = false;
    CPFA_state = RETURNING;
}

void GcfaController::LogVisit() {
    if (!grid_) {
        return;
    }
    const size_t now = SimulationTick();
    searched_ticks_ += now - search_since_;
    search_since_ = now;
    for (; searched_ticks_ >= log_ticks_; searched_ticks_ -= log_ticks_) {
        if (queue_.size() == queue_max_) {
            queue_.pop_front();
        }
        queue_.push_back(GetPosition());
    }
}

// -- the block ------------------------------------------------------------------------
void GcfaController::DepartToBlock(VisitGrid::Cell centre) {
    cells_ = BlockOrder(centre, server_->BlockCells(), server_->Grid().n());
    isInformed = false;
    isUsingSiteFidelity = false;
    in_block_ = false;
    to_block_ = NextCell();
    if (!to_block_) {  // a block wholly outside the forage range: cannot happen with 1 m cells
        SetRandomSearchLocation();
    }
}

bool GcfaController::NextCell() {
    const Real half = ForageRangeX.GetMax();
    while (!cells_.empty()) {
        const std::vector<Real> b = server_->Grid().Bounds(cells_.front(), half);
        cells_.erase(cells_.begin());
        if (b[2] <= b[0] || b[3] <= b[1]) {
            continue;
        }
        const CVector2 centre(RNG->Uniform(CRange<Real>(b[0], b[2])), RNG->Uniform(CRange<Real>(b[1], b[3])));
        points_.assign(1, centre);
        for (int k = 0; k < 8; ++k) {  // counter-clockwise from east, those inside the forage range
            const CVector2 p = centre + CVector2(spiral_radius_m_, CRadians(k * M_PI / 4));
            if (std::abs(p.GetX()) <= half && std::abs(p.GetY()) <= half) {
                points_.push_back(p);
            }
        }
        NextInBlock();
        return true;
    }
    return false;
}

void GcfaController::NextInBlock() {
    SetIsHeadingToNest(false);
    if (!points_.empty()) {
        SetTarget(points_.front());
        points_.erase(points_.begin());
    } else if (!NextCell()) {  // after the block's last point: CPFA's uninformed walk
        server_->Count("blocks_finished");
        in_block_ = false;
        isInformed = false;
        UninformedStep(false);
    }
}

// -- in the nest ----------------------------------------------------------------------
void GcfaController::Return() {
    if (!IsInTheNest()) {
        SetIsHeadingToNest(true);
        SetTarget(server_->Nest());
        return;
    }
    const Real lay = GetPoissonCDF(ResourceDensity, server_->LayRate());
    const Real follow = GetPoissonCDF(ResourceDensity, server_->FidelityRate());
    const Real r1 = RNG->Uniform(CRange<Real>(0.0, 1.0));
    const Real r2 = RNG->Uniform(CRange<Real>(0.0, 1.0));
    if (isHoldingFood) {
        server_->Deliver();
        if (lay > r1 && updateFidelity) {
            // CPFA-ARGoS stamps a pheromone with the whole seconds of its laying
            server_->LayPheromone(SiteFidelityPosition, static_cast<Real>(SimulationTick() / SimulationTicksPerSecond()));
        }
        TrailToShare.clear();
    }
    if (grid_) {
        server_->Upload(std::vector<CVector2>(queue_.begin(), queue_.end()));
        queue_.clear();
    }
    server_->Count("requests");
    if (updateFidelity && follow > r2) {  // site fidelity, only after a find
        SetIsHeadingToNest(false);
        SetTarget(SiteFidelityPosition);
        isInformed = true;
        server_->Count("site_fidelity");
    } else if (SetTargetPheromone()) {  // a waypoint, after a give-up too
        isInformed = true;
        isUsingSiteFidelity = false;
        server_->Count("waypoints");
    } else if (grid_) {
        DepartToBlock(server_->AssignBlock());
    } else {
        SetRandomSearchLocation();
        isInformed = false;
        isUsingSiteFidelity = false;
    }
    isGivingUpSearch = false;
    CPFA_state = DEPARTING;
    isHoldingFood = false;
}

REGISTER_CONTROLLER(GcfaController, "gcfa_controller")
