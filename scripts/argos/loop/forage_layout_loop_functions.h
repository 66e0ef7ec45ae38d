// Loop functions of our own for the ARGoS reference runs (scripts/argos/README.md): the
// resources where a layout file written by our engine puts them (or where CPFA-ARGoS's own
// generator does, written out), and each delivery written out: its time, and the robot, the
// place the resource lay and when it was picked up, as our records' deliveries. They
// subclass CPFA-ARGoS's loop functions, on which its controller depends; nothing of
// CPFA-ARGoS is copied here.
#ifndef FORAGE_LAYOUT_LOOP_FUNCTIONS_H
#define FORAGE_LAYOUT_LOOP_FUNCTIONS_H

#include <source/CPFA/CPFA_loop_functions.h>

#include <array>
#include <string>
#include <vector>

class ForageLayoutLoopFunctions : public CPFA_loop_functions {
public:
    void Init(argos::TConfigurationNode& node) override;
    void PostStep() override;
    bool IsExperimentFinished() override;
    void PostExperiment() override;

private:
    void ReadLayout(const std::string& path);
    void KeepLayout(const std::string& placed);
    void CountDeliveries();
    void Track(bool finishing);

    std::string out_path_;
    size_t total_ = 0;
    size_t counted_ = 0;
    std::vector<double> delivery_s_;
    bool written_ = false;

    // who carries what: a resource gone from FoodList since the last look was picked up by
    // the robot that holds one now and did not then, standing on it; a robot that held one
    // and holds none now has delivered it (CPFA-ARGoS's robots put one down only in the nest)
    struct Carried {
        bool holding = false;
        argos::CVector2 from;
        double picked_s = 0.0;
    };
    std::vector<Carried> carried_;  // by robot id (foot-bot fbN: N)
    std::vector<argos::CVector2> food_before_;
    std::vector<std::array<double, 5>> deliveries_;  // [time_s, robot, x, y, picked_s]
};

#endif
