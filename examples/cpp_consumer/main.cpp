// Uses the installed library: one PID step and one MIT-mode command frame.
#include <cstdio>

#include "servoloop/control/pid.hpp"
#include "servoloop/drivers/mit_codec.hpp"
#include "servoloop/drivers/mit_drive.hpp"

int main() {
  using namespace servoloop;
  control::Pid pid(control::PidParams::parallel(1, 0.001, 2.0, 0.0, 0.0));
  const double u = pid.update(1.0, 0.25);  // P only: 2 * (1 - 0.25)
  drivers::MitDriveParams p;
  p.node_id = 3;
  p.limits = *drivers::mit::model_limits("AK80-6");
  drivers::MitDrive drive(p);
  can::Frame f[2];
  servoloop::JointCommand cmd;
  cmd.torque_nm = u;
  const std::size_t n = drive.encode_command(cmd, f);
  std::printf("u=%.3f frames=%zu id=%u len=%u\n", u, n, f[0].id, static_cast<unsigned>(f[0].len));
  return (n == 1 && f[0].id == 3 && u == 1.5) ? 0 : 1;
}
