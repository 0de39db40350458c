#pragma once
// Runtime assembly: turns a validated Config into open buses, drives, controllers and a control
// loop, brings the drives up, runs the loop on a real-time thread and takes everything down
// safely. All allocation happens here, before the loop starts.
#include <atomic>
#include <chrono>
#include <functional>
#include <memory>
#include <optional>
#include <pthread.h>
#include <string>
#include <vector>

#include "servoloop/can/bus.hpp"
#include "servoloop/can/bus_reopener.hpp"
#include "servoloop/control/controller.hpp"
#include "servoloop/daemon/config.hpp"
#include "servoloop/daemon/crash_guard.hpp"
#include "servoloop/daemon/frame_tap.hpp"
#include "servoloop/drivers/drive.hpp"
#include "servoloop/rt/control_loop.hpp"
#include "servoloop/rt/stall_detector.hpp"

namespace servoloop::daemon {

/// What the operating system granted the control thread (reported, never fatal).
struct RealtimeReport {
  bool sched_fifo = false;
  int priority = 0;
  bool memory_locked = false;
  bool cpu_pinned = false;
  std::vector<std::string> notes;  ///< why something was not granted
};

/// Opens the bus one [buses.<name>] table describes (called once per bus, in file order, by the
/// Runtime constructor). The loop only ever sees the can::Bus interface, so what a factory
/// returns changes nothing on the real-time path; tests return in-process buses (VirtualBus)
/// whose wait_readable() lets simulated drives answer on the waiting thread, which is all
/// enable() needs (tests/cpp/daemon/sim_rig.hpp). Runtime itself never steps a simulator.
using BusFactory = std::function<std::unique_ptr<can::Bus>(const BusConfig&)>;

class Runtime {
 public:
  /// open_bus empty (the default): SocketCAN on BusConfig::interface, as servoloopd runs.
  explicit Runtime(Config config, BusFactory open_bus = {});
  ~Runtime();
  Runtime(const Runtime&) = delete;
  Runtime& operator=(const Runtime&) = delete;

  /// Enable every drive and wait (bounded) until each has answered; sets hold setpoints.
  /// Throws TimeoutError naming the joints that stayed silent.
  void enable(std::chrono::milliseconds timeout);

  /// Start the control thread (SCHED_FIFO and mlockall when permitted). When stop_signal is
  /// given, the thread also reads it every cycle and runs its stop sequence once it is true (the
  /// daemon's signal flag: a signal reaches the drives without another thread on the path).
  void start(const std::atomic<bool>* stop_signal = nullptr);

  /// Disable every drive and end the control thread: with the thread running it runs the stop
  /// sequence itself (running joints braked to rest, then disable frames for loop.stop_cycles
  /// cycles) and is joined, its liveness checked while it brakes; frames a bus refused are sent
  /// again from here. Without the thread the disable frames are sent from here. Idempotent;
  /// ~Runtime calls it once enable() has begun.
  void stop();

  /// Ask the control thread to run its stop sequence from its next cycle (any thread, and
  /// async-signal-safe); stop() then joins it.
  void request_stop() noexcept;

  /// Liveness, from a thread other than the control thread (the socket thread each round, stop()
  /// while it waits): when the control thread's cycle counter has stood still for loop.stall_ms
  /// (running, faulted or still stopping; not once stopped), sends
  /// every drive the disable frames encoded at start() from this thread, asks the control thread
  /// to stop, and returns true from then on (a stall is latched). False while the thread runs.
  bool check_liveness(std::int64_t now_ns);
  /// True once check_liveness() found the control thread stalled.
  bool stalled() const noexcept { return stall_.stalled(); }

  /// Validate and publish a new setpoint; returns an error message, or empty on success.
  std::string set_setpoint(std::string_view joint, double position_rad, double velocity_rad_s,
                           double torque_ff_nm);

  std::optional<std::size_t> joint_index(std::string_view name) const;

  /// Every drive's disable frames as they would be sent now (then the SYNC of buses that carry
  /// one), each with its bus: what a CrashGuard sends if the process dies.
  std::vector<EmergencyFrame> emergency_frames() const;

  /// Outside the loop (the server's tick): reopen buses whose adapter went away, with backoff.
  void service_buses(std::int64_t now_ns);
  /// The reopener of bus i (attempts, last failure) for status reports.
  const can::BusReopener& reopener(std::size_t i) const noexcept { return reopeners_[i]; }
  /// Bus i (its counters() may make a syscall: not for the loop thread).
  const can::Bus& bus(std::size_t i) const noexcept { return buses_[i]->inner(); }
  const Config& config() const noexcept { return config_; }
  rt::ControlLoop& loop() noexcept { return *loop_; }
  const RealtimeReport& realtime() const noexcept { return realtime_; }
  /// What enable() established about each drive's own command timeout, one line per joint
  /// ("WARNING: not confirmed: ..." where loop.require_drive_watchdog = false let it start).
  const std::vector<std::string>& drive_checks() const noexcept { return drive_checks_; }
  /// What opening the buses established about their interfaces' bit timing, one line per bus
  /// that could not be verified ("bus 'can0': bit rate not verified: ... vcan ..."); a mismatch
  /// is a CanError from the constructor instead. Empty with a BusFactory.
  const std::vector<std::string>& bus_checks() const noexcept { return bus_checks_; }
  bool running() const noexcept { return thread_started_; }
  /// Every bus's frames, for subscribers that ask for them (off until one does).
  FrameTap& frame_tap() noexcept { return frame_tap_; }

 private:
  static void* thread_main(void* self);
  /// Every drive's frames from encode; with only_unready, the drives that are ready get their
  /// resting command instead (it feeds their watchdogs).
  void send_to_all(std::size_t (drivers::Drive::*encode)(std::span<can::Frame>) noexcept, bool only_unready = false);
  /// Run each protocol's node set-up (CiA 402: PDO mapping, mode, heartbeat over SDO; NMT start).
  void configure_nodes();
  /// One SYNC on every bus that carries one (CiA 402), outside the loop (enable, stop).
  void send_sync();
  /// The loop's options for bus b (SYNC, heartbeat); records whether it carries a SYNC.
  rt::LoopBusOptions bus_options(const BusConfig& b);

  Config config_;
  FrameTap frame_tap_;  // before buses_: each TappedBus refers to it
  std::vector<std::unique_ptr<TappedBus>> buses_;  // each wraps the bus its factory opened
  std::vector<std::unique_ptr<drivers::Drive>> drives_;
  std::vector<std::unique_ptr<control::Controller>> controllers_;
  std::vector<std::unique_ptr<rt::JointEstimator>> estimators_;  // per joint; nullptr = none
  std::unique_ptr<rt::ControlLoop> loop_;
  std::vector<can::BusReopener> reopeners_;  // one per bus, polled by service_buses()
  std::vector<bool> sync_bus_;               // per bus: SYNC after commands
  RealtimeReport realtime_;
  pthread_t thread_{};
  bool thread_started_ = false;
  bool enabled_ = false;  // enable() has sent frames and stop() has not disabled since
  std::atomic<bool> stop_{false};
  const std::atomic<bool>* stop_signal_ = &stop_;  // what the control thread's run() reads
  rt::StallDetector stall_;                        // fed by check_liveness()
  std::vector<EmergencyFrame> stall_frames_;       // disable frames encoded at start()
  std::vector<std::string> drive_checks_;          // configure_nodes(): each drive's timeout
  std::vector<std::string> bus_checks_;            // constructor: links not verified
};

}  // namespace servoloop::daemon
