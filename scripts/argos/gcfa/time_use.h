// Where the robots' time goes, by the definitions of our world's world/time_use.py: each
// robot's phase (GcfaController::Phase), one sample a simulated second of robot-seconds in
// each phase and of those within 1 m of the arena's edge, pick-ups by the phase before,
// give-ups (a search left for returning), blocks reached and finished, and the avoidance
// manoeuvres begun (BaseController's collision counter). Written with grid.json.
#ifndef FORAGE_TIME_USE_H
#define FORAGE_TIME_USE_H

#include <map>
#include <ostream>
#include <string>
#include <vector>

class TimeUse {
public:
    // one robot after a step: its phase, whether it holds a resource, where its centre is
    void See(size_t id, const std::string& phase, bool holding);
    void Sample(size_t id, double x, double y, double half, double forage_half);
    void Write(std::ostream& out, long avoids) const;

private:
    struct Robot {
        std::string phase;
        bool holding = false;
    };
    std::vector<Robot> robots_;
    std::map<std::string, double> counts_;
};

#endif
