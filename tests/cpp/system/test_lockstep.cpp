// The whole cycle in lockstep: ControlLoop + MitDrive + PidController on one VirtualBus, the
// simulated MIT drive (SimRunner) on another endpoint of the same hub. Same code as the daemon
// runs on SocketCAN, with simulated time: deterministic, so results are compared bit for bit.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>

#include "alloc_counter.hpp"
#include "servoloop/can/virtual_bus.hpp"
#include "servoloop/control/pid_controller.hpp"
#include "servoloop/drivers/mit_codec.hpp"
#include "servoloop/drivers/mit_drive.hpp"
#include "servoloop/rt/control_loop.hpp"
#include "servoloop/sim/sim_runner.hpp"

using namespace servoloop;

namespace {

constexpr std::int64_t kPeriodNs = 1'000'000;

struct Bench {
  can::VirtualBusHub hub{1024};
  can::VirtualBus loop_bus{hub};
  can::VirtualBus sim_bus{hub};
  sim::SimRunner runner{sim_bus};
  drivers::MitDrive drive;
  control::PidController pid;
  std::unique_ptr<rt::ControlLoop> loop;
  std::int64_t t_ns = 0;

  static drivers::MitDriveParams drive_params() {
    drivers::MitDriveParams p;
    p.node_id = 1;
    p.limits = *drivers::mit::model_limits("AK80-6");
    return p;
  }
  static control::PidControllerOptions pid_options() {
    control::PidJointOptions j;
    j.kp = 25.0;
    j.ki = 10.0;
    j.kd = 1.2;
    j.derivative = control::DerivativeMode::kMeasured;
    j.anti_windup = control::AntiWindup::kBackCalculation;
    j.torque_limit_nm = 6.0;
    return {1e-3, {j}, 3};
  }

  explicit Bench(std::uint32_t watchdog_cycles = 20) : drive(drive_params()), pid(pid_options()) {
    sim::SimulatedMitDriveParams sp;
    sp.node_id = 1;
    sp.limits = drive_params().limits;
    sim::DcMotorParams motor;
    motor.load_inertia = 0.01;
    motor.viscous = 0.05;
    motor.coulomb = 0.05;
    runner.add_drive(sp, motor);
    rt::LoopJoint j;
    j.drive = &drive;
    j.bus = 0;
    j.torque_limit_nm = 6.0;
    j.limits = {-3.0, 3.0, 30.0};
    rt::LoopParams lp;
    lp.rate_hz = 1000.0;
    lp.supervisor.watchdog_cycles = watchdog_cycles;
    loop = std::make_unique<rt::ControlLoop>(lp, std::vector<can::Bus*>{&loop_bus}, std::vector<rt::LoopJoint>{j},
                                             std::vector<rt::ControllerGroup>{{&pid, {0}}}, 4096);
  }

  void enable() {
    can::Frame f[2];
    const std::size_t n = drive.encode_enable(f);
    for (std::size_t i = 0; i < n; ++i) ASSERT_EQ(loop_bus.send(f[i]), can::SendStatus::kOk);
    runner.step(kPeriodNs);
    loop->read_feedback();
    ASSERT_GT(drive.feedback_count(), 0u);
    loop->arm();
  }

  void set_position(double p) {
    rt::SetpointTable t = loop->setpoints().load();
    t.joints[0].position_rad = p;
    loop->setpoints().store(t);
  }

  // One period: the loop runs its cycle, then the simulated drive answers and time advances.
  void tick(bool sim_alive = true) {
    loop->cycle(t_ns, t_ns);
    if (sim_alive) {
      runner.step(kPeriodNs);
    } else {
      can::Frame sink[64];
      while (sim_bus.receive(sink) > 0) {
      }
    }
    t_ns += kPeriodNs;
  }
};

}  // namespace

TEST(Lockstep, JointSettlesAtTheSetpointThroughTheMitProtocol) {
  Bench b;
  b.enable();
  b.set_position(1.0);
  for (int k = 0; k < 8000; ++k) b.tick();  // 8 s: the integrator works off Coulomb friction
  const rt::LoopStatus s = b.loop->status().load();
  EXPECT_EQ(s.fault.reason, rt::FaultReason::kNone);
  // The joint position reported over the wire, 16-bit quantized over +-12.5 rad (0.38 mrad LSB).
  EXPECT_NEAR(b.drive.state().position_rad, 1.0, 2e-3);
  EXPECT_NEAR(b.runner.drive(0).position_rad(), 1.0, 2e-3);
  EXPECT_LT(std::fabs(b.drive.state().velocity_rad_s), 0.05);
  EXPECT_EQ(s.rx_malformed, 0u);
  EXPECT_EQ(s.tx_failed, 0u);
}

TEST(Lockstep, RunsAreBitForBitReproducible) {
  auto run = [] {
    Bench b;
    b.enable();
    b.set_position(0.7);
    for (int k = 0; k < 800; ++k) b.tick();
    return std::pair{b.runner.drive(0).position_rad(), b.drive.state().torque_nm};
  };
  const auto a = run();
  const auto c = run();
  EXPECT_EQ(a.first, c.first);
  EXPECT_EQ(a.second, c.second);
}

TEST(Lockstep, CycleAllocatesNothing) {
  Bench b;
  b.enable();
  b.set_position(0.5);
  for (int k = 0; k < 10; ++k) b.tick();  // first cycles may touch lazily initialized state
  servoloop::test::AllocationGuard guard;
  for (int k = 0; k < 500; ++k) b.tick();
  EXPECT_EQ(guard.count(), 0u) << "ControlLoop::cycle + drivers + PID + VirtualBus + simulator";
}

TEST(Lockstep, SilentDriveTripsTheWatchdogAndTheLoopCommandsZeroTorque) {
  Bench b(/*watchdog_cycles=*/20);
  b.enable();
  b.set_position(1.0);
  for (int k = 0; k < 100; ++k) b.tick();
  ASSERT_GT(std::fabs(b.loop->status().load().last.joints[0].command_nm), 0.0);
  int cycles = 0;
  while (b.loop->status().load().fault.reason == rt::FaultReason::kNone && cycles < 100) {
    b.tick(/*sim_alive=*/false);
    ++cycles;
  }
  const rt::LoopStatus s = b.loop->status().load();
  EXPECT_EQ(s.fault.reason, rt::FaultReason::kFeedbackTimeout);
  EXPECT_EQ(s.fault.joint, 0);
  // The first silent tick still reads the reply to the last command the simulator answered;
  // then 20 consecutive cycles without feedback latch the fault: exactly watchdog_cycles.
  EXPECT_EQ(cycles, 1 + 20);
  EXPECT_EQ(s.fault.value, 20.0);
  EXPECT_EQ(s.last.state, rt::LoopState::kFault);
  // What goes on the wire afterwards: decoded on the simulator's side of the bus.
  b.loop->cycle(b.t_ns, b.t_ns);
  can::Frame frames[8];
  const std::size_t n = b.sim_bus.receive(frames);
  ASSERT_GE(n, 1u);
  const auto cmd = drivers::mit::decode_command(b.drive.params().limits, frames[n - 1].payload());
  ASSERT_TRUE(cmd.has_value());
  const auto& lim = b.drive.params().limits;
  EXPECT_NEAR(cmd->torque_nm, 0.0, (lim.t_max - lim.t_min) / 4095 + 1e-12);  // zero within one 12-bit LSB
  EXPECT_EQ(cmd->kp_nm_per_rad, 0.0);
  EXPECT_EQ(cmd->kd_nm_s_per_rad, 0.0);
}
