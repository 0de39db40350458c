#pragma once
// The daemon on simulated drives, in one process and without SocketCAN. Runtime's bus factory
// (SimRig::factory()) opens one SimBus per [buses.<name>]: a VirtualBus endpoint for the daemon,
// and a SimRunner on a peer endpoint of the same hub serving the simulated drives of the rig's
// motor specs (servoloop-sim's --motor syntax; a spec's bus= is the interface it answers on).
//
// Why the simulated drives run from the SimBus's own calls and not on a thread of their own: a
// VirtualBusHub and its endpoints are single-threaded by contract (no locks), so the simulator
// runs on whichever thread is using the daemon's end:
//  - wait_readable(), which Runtime::enable() and the SDO client call while they wait for
//    replies, serves the daemon's frames and integrates the real time elapsed since the last
//    real-time step (sleeping up to 1 ms when nothing has come back): replies arrive during the
//    wait as on a real bus, and the drives' own timeouts (command timeout, ODrive watchdog,
//    heartbeat) see real time;
//  - step(dt) is the lockstep step: tests call runtime.loop().cycle(t, t), then rig.step(period),
//    so the loop runs on simulated time and the results do not depend on the machine's load;
//  - with serve_on_receive(true), receive() first catches up with the real clock too, so a loop
//    started with Runtime::start() is answered on its own thread (the test thread must then leave
//    the SimBus alone, except counters(), until Runtime::stop() has joined that thread).
// Every frame the daemon sends is recorded (sent()), so tests count what went on the wire.
#include <time.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "servoloop/can/bus.hpp"
#include "servoloop/can/virtual_bus.hpp"
#include "servoloop/core/time.hpp"
#include "servoloop/daemon/config.hpp"
#include "servoloop/daemon/runtime.hpp"
#include "servoloop/drivers/mit_codec.hpp"
#include "servoloop/drivers/odrive_codec.hpp"
#include "servoloop/rt/control_loop.hpp"
#include "servoloop/sim/mit_spec.hpp"
#include "servoloop/sim/robot_plant.hpp"
#include "servoloop/sim/sim_config.hpp"
#include "servoloop/sim/sim_runner.hpp"

namespace servoloop::test {

class SimBus final : public can::Bus {
 public:
  /// Frames of the daemon's kept for sent() (preallocated: recording never allocates).
  static constexpr std::size_t kLogCapacity = 1 << 15;
  static constexpr std::int64_t kPollNs = 1'000'000;          ///< longest sleep in wait_readable [ns]
  static constexpr std::int64_t kMaxCatchUpNs = 20'000'000;   ///< most real time integrated at once [ns]

  SimBus(std::string interface, bool fd)
      : interface_(std::move(interface)),
        daemon_end_(hub_, {.fd = fd}),
        sim_end_(hub_, {.fd = fd}),
        fd_(fd),
        runner_(sim_end_) {
    log_.reserve(kLogCapacity);
  }

  can::SendStatus send(const can::Frame& frame) noexcept override {
    const can::SendStatus s = daemon_end_.send(frame);
    if (s == can::SendStatus::kOk) {
      if (log_.size() < log_.capacity()) log_.push_back(frame);
      else ++log_dropped_;
    }
    return s;
  }

  std::size_t receive(std::span<can::Frame> out) noexcept override {
    while (held_.load()) {  // a stalled control thread (hold_receive)
      timespec ts{0, 1'000'000};
      ::nanosleep(&ts, nullptr);
    }
    if (serve_on_receive_) catch_up();
    return daemon_end_.receive(out);
  }

  bool wait_readable(std::int64_t timeout_ns) noexcept override {
    catch_up();
    if (daemon_end_.pending() == 0 && timeout_ns > 0) {
      const std::int64_t ns = std::min(timeout_ns, kPollNs);
      timespec ts{0, static_cast<long>(ns)};
      ::nanosleep(&ts, nullptr);
      catch_up();
    }
    return daemon_end_.pending() > 0;
  }

  can::BusCounters counters() const noexcept override { return daemon_end_.counters(); }
  int last_error() const noexcept override { return daemon_end_.last_error(); }

  /// Lockstep: the drives answer what the daemon sent, then dt_ns [ns] of simulated time pass.
  /// While silent, the daemon's frames are read and dropped instead (a drive that stopped answering).
  void step(std::int64_t dt_ns) noexcept {
    last_real_ns_ = -1;  // a later real-time step starts from its own call, not from before this one
    if (other_end_) drain(*other_end_);  // the third node only sends
    if (silent_) {
      drop_daemon_frames();
      return;
    }
    runner_.step(dt_ns);
    if (deaf_) drop_replies();
  }

  /// Let the drives boot (one sub-step: CiA 402 nodes send their boot-up and enter
  /// pre-operational) before the daemon opens the bus, as servoloop-sim's drives have long booted
  /// when servoloopd starts; what they sent meanwhile is not seen by the daemon.
  void power_up() noexcept {
    runner_.advance(runner_.params().substep_ns);
    can::Frame sink[64];
    while (daemon_end_.receive(sink) > 0) {
    }
  }

  /// While set, the simulated drives neither see frames nor advance (their bus is cut).
  void set_silent(bool silent) noexcept { silent_ = silent; }
  /// While set, the drives see and run the daemon's frames but their replies are lost (lockstep
  /// step() only): feedback loss with the motors still moving.
  void set_deaf(bool deaf) noexcept { deaf_ = deaf; }
  /// A frame from a third node on the bus (another process, a second master): both the daemon
  /// and the simulated drives receive it.
  /// (The third node joins the bus on first use: a port nobody reads would fill and block it.)
  void send_from_another_node(const can::Frame& frame) {
    if (!other_end_) other_end_ = std::make_unique<can::VirtualBus>(hub_, can::VirtualBusOptions{.fd = fd_});
    other_end_->send(frame);
  }
  /// While set, receive() also runs the simulated drives on the real clock (Runtime::start()).
  void serve_on_receive(bool on) noexcept { serve_on_receive_ = on; }
  /// While on, receive() blocks (any thread): the control thread stalls in its read phase.
  void hold_receive(bool on) noexcept { held_.store(on); }

  const std::string& interface() const noexcept { return interface_; }
  sim::SimRunner& runner() noexcept { return runner_; }
  /// Frames the daemon sent since the last clear_sent(), oldest first.
  std::span<const can::Frame> sent() const noexcept { return log_; }
  void clear_sent() noexcept { log_.clear(); }
  /// Sent frames not kept because the log was full (tests check it is 0).
  std::uint64_t log_dropped() const noexcept { return log_dropped_; }
  /// How many of sent() satisfy pred.
  std::size_t count_sent(const std::function<bool(const can::Frame&)>& pred) const {
    return static_cast<std::size_t>(std::count_if(log_.begin(), log_.end(), pred));
  }

 private:
  void catch_up() noexcept {
    if (silent_) {
      drop_daemon_frames();
      return;
    }
    const std::int64_t now = monotonic_ns();
    const std::int64_t elapsed = last_real_ns_ < 0 ? 0 : std::min(now - last_real_ns_, kMaxCatchUpNs);
    last_real_ns_ = now;
    runner_.step(elapsed);
  }
  static void drain(can::VirtualBus& end) noexcept {
    can::Frame sink[64];
    while (end.receive(sink) > 0) {
    }
  }
  void drop_replies() noexcept { drain(daemon_end_); }
  void drop_daemon_frames() noexcept {
    can::Frame sink[64];
    while (sim_end_.receive(sink) > 0) {
    }
  }

  std::string interface_;
  can::VirtualBusHub hub_{1024};
  can::VirtualBus daemon_end_;
  can::VirtualBus sim_end_;
  bool fd_;
  std::unique_ptr<can::VirtualBus> other_end_;  // the third node of send_from_another_node()
  sim::SimRunner runner_;
  std::vector<can::Frame> log_;
  std::uint64_t log_dropped_ = 0;
  std::int64_t last_real_ns_ = -1;
  bool silent_ = false;
  bool deaf_ = false;
  std::atomic<bool> held_{false};
  bool serve_on_receive_ = false;
};

/// The simulated side of a daemon: motor specs by interface, and the SimBuses the Runtime opened
/// (owned by the Runtime: valid while it lives).
class SimRig {
 public:
  /// specs: servoloop-sim --motor specs; one without bus= answers on "vcan0".
  explicit SimRig(const std::vector<std::string>& specs) {
    for (const auto& s : specs) {
      specs_.push_back(sim::parse_motor_spec(s));
      if (specs_.back().bus.empty()) specs_.back().bus = "vcan0";
    }
  }

  /// A rigid-body robot (servoloop-sim --robot) on `interface`: one plant integrating `model`
  /// whose moving joints are MIT drives of `drive_model` with node ids `ids`, in coordinate order.
  struct Robot {
    std::string interface;
    dynamics::Model model;
    double viscous_nm_s_per_rad = 0.0;
    std::string drive_model = "AK80-6";
    std::vector<std::uint32_t> ids;
    Eigen::VectorXd position{};  ///< at rest here when the daemon opens the bus; empty = zeros
  };
  SimRig(const std::vector<std::string>& specs, Robot robot) : SimRig(specs) { robots_.push_back(std::move(robot)); }

  /// A Runtime bus factory opening SimBuses with the simulated drives of this rig's specs.
  daemon::BusFactory factory() {
    return [this](const daemon::BusConfig& b) -> std::unique_ptr<can::Bus> {
      auto bus = std::make_unique<SimBus>(b.interface, b.fd);
      for (const auto& spec : specs_) {
        if (spec.bus == b.interface) bus->runner().add(sim::make_simulated_drive(spec));
      }
      for (const Robot& robot : robots_) {
        if (robot.interface != b.interface) continue;
        auto& plant = bus->runner().add_plant(
            std::make_unique<sim::RobotPlant>(robot.model, Eigen::VectorXd::Constant(1, robot.viscous_nm_s_per_rad),
                                              robot.position));
        for (std::size_t j = 0; j < robot.ids.size(); ++j) {
          sim::MotorSpec m;
          m.protocol = "mit";
          m.bus = robot.interface;
          m.node_id = robot.ids[j];
          m.model = robot.drive_model;
          bus->runner().add(sim::make_simulated_mit_drive(m, plant, j));
        }
      }
      bus->power_up();
      buses_.emplace_back(b.name, bus.get());
      return bus;
    };
  }

  /// The SimBus of the config's bus `name` (throws if the Runtime did not open it).
  SimBus& bus(std::string_view name) const {
    for (const auto& [n, b] : buses_) {
      if (n == name) return *b;
    }
    throw std::out_of_range("no SimBus for bus '" + std::string(name) + "'");
  }
  std::size_t bus_count() const noexcept { return buses_.size(); }

  /// The simulated drive with node_id on bus `name`.
  sim::SimulatedDrive& drive(std::string_view name, std::uint32_t node_id) const {
    sim::SimRunner& r = bus(name).runner();
    for (std::size_t i = 0; i < r.drive_count(); ++i) {
      if (r.drive(i).node_id() == node_id) return r.drive(i);
    }
    throw std::out_of_range("no simulated drive " + std::to_string(node_id) + " on bus '" + std::string(name) + "'");
  }

  /// Lockstep: every bus's drives answer, then dt_ns [ns] pass.
  void step(std::int64_t dt_ns) const noexcept {
    for (const auto& nb : buses_) nb.second->step(dt_ns);
  }
  void clear_sent() const noexcept {
    for (const auto& nb : buses_) nb.second->clear_sent();
  }

 private:
  std::vector<sim::MotorSpec> specs_;
  std::vector<Robot> robots_;
  std::vector<std::pair<std::string, SimBus*>> buses_;
};

/// The whole daemon (config text -> parse_config -> Runtime on a SimRig) run in lockstep:
/// tick() is one loop cycle at simulated time t_ns followed by one period of the simulated drives.
struct LockstepDaemon {
  SimRig rig;
  daemon::Runtime runtime;
  std::int64_t t_ns = 0;

  LockstepDaemon(std::string_view toml, const std::vector<std::string>& specs)
      : rig(specs), runtime(daemon::parse_config(toml), rig.factory()) {}
  LockstepDaemon(std::string_view toml, SimRig::Robot robot, const daemon::ParseOptions& options)
      : rig({}, std::move(robot)), runtime(daemon::parse_config(toml, "<test>", options), rig.factory()) {}

  void tick(int cycles = 1) {
    for (int k = 0; k < cycles; ++k) {
      runtime.loop().cycle(t_ns, t_ns);
      rig.step(runtime.loop().period_ns());
      t_ns += runtime.loop().period_ns();
    }
  }
  rt::LoopStatus status() { return runtime.loop().status().load(); }
  /// The setpoint the loop holds for joint i (what set_setpoint / "set" stored).
  servoloop::Setpoint setpoint(std::size_t i) { return runtime.loop().setpoints().load().joints[i]; }
};

/// What a frame the daemon sent is, decoded independently of the daemon's drivers' state.
namespace wire {

inline bool is_mit_special(const can::Frame& f, std::uint32_t node, drivers::mit::MitSpecial what) {
  return !f.extended && f.id == node && drivers::mit::decode_special(f.payload()) == what;
}
/// An MIT impedance command to node with zero gains and zero torque (what disabling sends first).
inline bool is_mit_zero_command(const can::Frame& f, std::uint32_t node, std::string_view model) {
  if (f.extended || f.id != node || drivers::mit::decode_special(f.payload())) return false;
  const auto limits = drivers::mit::model_limits(model);
  const auto c = drivers::mit::decode_command(*limits, f.payload());
  const double torque_lsb = (limits->t_max - limits->t_min) / 4095;
  return c && c->kp_nm_per_rad == 0.0 && c->kd_nm_s_per_rad == 0.0 && std::abs(c->torque_nm) <= torque_lsb;
}
/// ODrive Set_Axis_State(state) to node.
inline bool is_odrive_axis_state(const can::Frame& f, std::uint32_t node, drivers::odrive::AxisState state) {
  if (f.extended || f.rtr || f.id != drivers::odrive::can_id(node, drivers::odrive::Cmd::kSetAxisState) || f.len < 4) {
    return false;
  }
  const std::uint32_t v = f.data[0] | (f.data[1] << 8) | (f.data[2] << 16) | (static_cast<std::uint32_t>(f.data[3]) << 24);
  return v == static_cast<std::uint32_t>(state);
}
/// RPDO1 (COB-ID 0x200 + node) whose first mapped object, the controlword, is controlword.
inline bool is_cia402_rpdo1(const can::Frame& f, std::uint32_t node, std::uint16_t controlword) {
  return !f.extended && f.id == 0x200 + node && f.len >= 2 && (f.data[0] | (f.data[1] << 8)) == controlword;
}
inline bool is_sync(const can::Frame& f) { return !f.extended && f.id == 0x080 && f.len == 0; }

}  // namespace wire

}  // namespace servoloop::test
