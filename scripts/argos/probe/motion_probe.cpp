// A foot-bot controller that drives its wheels on a fixed schedule and logs what the
// positioning sensor reads each tick, to measure how ARGoS's dynamics2d turns a wheel
// command into motion (scripts/argos/README.md, "The motion probe"). The schedule mimics
// CPFA-ARGoS's timed movements: a command set for some ticks, kept one tick more.
#include <argos3/core/control_interface/ci_controller.h>
#include <argos3/core/utility/logging/argos_log.h>
#include <argos3/plugins/robots/generic/control_interface/ci_differential_steering_actuator.h>
#include <argos3/plugins/robots/generic/control_interface/ci_positioning_sensor.h>

using namespace argos;

class CMotionProbe : public CCI_Controller {
public:
  void Init(TConfigurationNode& node) override {
    wheels_ = GetActuator<CCI_DifferentialSteeringActuator>("differential_steering");
    position_ = GetSensor<CCI_PositioningSensor>("positioning");
    GetNodeAttributeOrDefault(node, "turn_ticks", turn_ticks_, turn_ticks_);
    GetNodeAttributeOrDefault(node, "drive_ticks", drive_ticks_, drive_ticks_);
  }

  void ControlStep() override {
    ++tick_;
    CRadians z, y, x;
    position_->GetReading().Orientation.ToEulerAngles(z, y, x);
    LOG << "tick " << tick_ << " x " << position_->GetReading().Position.GetX() << " y "
        << position_->GetReading().Position.GetY() << " heading " << z.GetValue() << std::endl;
    const int turn_from = 3, drive_from = 20;
    if (tick_ >= turn_from && tick_ < turn_from + turn_ticks_) {
      wheels_->SetLinearVelocity(-8, 8);  // CPFA-ARGoS's left turn at RobotRotationSpeed 8
    } else if (tick_ == turn_from + turn_ticks_) {
      // kept, as BaseController::Move keeps it on the tick a movement's count runs out
    } else if (tick_ >= drive_from && tick_ < drive_from + drive_ticks_) {
      wheels_->SetLinearVelocity(16, 16);
    } else if (tick_ == drive_from + drive_ticks_) {
    } else {
      wheels_->SetLinearVelocity(0, 0);
    }
  }

private:
  CCI_DifferentialSteeringActuator* wheels_ = nullptr;
  CCI_PositioningSensor* position_ = nullptr;
  int tick_ = 0, turn_ticks_ = 3, drive_ticks_ = 8;
};

REGISTER_CONTROLLER(CMotionProbe, "motion_probe_controller")
