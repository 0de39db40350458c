#pragma once
// The joint the lockstep system tests run: an AK80-6 on node 1 under the demo's PID gains, and
// its simulated counterpart (a light load with viscous friction), shared by the test rigs.
#include "servoloop/control/pid_controller.hpp"
#include "servoloop/drivers/mit_codec.hpp"
#include "servoloop/drivers/mit_drive.hpp"
#include "servoloop/sim/sim_runner.hpp"

namespace servoloop::test {

inline constexpr double kDemoTorqueLimitNm = 6.0;

/// Host side: MIT drive of an AK80-6 on node 1.
inline drivers::MitDriveParams demo_drive_params() {
  drivers::MitDriveParams p;
  p.node_id = 1;
  p.limits = *drivers::mit::model_limits("AK80-6");
  return p;
}

/// The demo's PID (kp 25, ki 10, kd 1.2 on the measured velocity) at 1 kHz.
inline control::PidControllerOptions demo_pid_options(control::AntiWindup anti_windup) {
  control::PidJointOptions j;
  j.kp = 25.0;
  j.ki = 10.0;
  j.kd = 1.2;
  j.derivative = control::DerivativeMode::kMeasured;
  j.anti_windup = anti_windup;
  j.torque_limit_nm = kDemoTorqueLimitNm;
  return {1e-3, {j}};  // derivative_window: the default 3
}

/// Drive side: the simulated AK80-6 on node 1 with a 0.01 kg m^2 load and 0.05 N m s/rad of
/// viscous friction, plus coulomb_nm [N m] of Coulomb friction.
inline sim::SimulatedMitDrive& add_demo_sim_drive(sim::SimRunner& runner, double coulomb_nm) {
  sim::SimulatedMitDriveParams sp;
  sp.node_id = 1;
  sp.limits = demo_drive_params().limits;
  sim::DcMotorParams motor;
  motor.load_inertia = 0.01;
  motor.viscous = 0.05;
  motor.coulomb = coulomb_nm;
  return runner.add_drive(sp, motor);
}

}  // namespace servoloop::test
