// Loop functions of our own for the ARGoS reference runs (scripts/argos/README.md): the
// resources where a layout file written by our engine puts them (or where CPFA-ARGoS's own
// generator does, written out), and the time of each delivery written out. They subclass CPFA-ARGoS's loop functions, on which its
// controller depends; nothing of CPFA-ARGoS is copied here.
#ifndef FORAGE_LAYOUT_LOOP_FUNCTIONS_H
#define FORAGE_LAYOUT_LOOP_FUNCTIONS_H

#include <source/CPFA/CPFA_loop_functions.h>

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

    std::string out_path_;
    size_t total_ = 0;
    size_t counted_ = 0;
    std::vector<double> delivery_s_;
    bool written_ = false;
};

#endif
