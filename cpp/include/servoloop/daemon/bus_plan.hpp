#pragma once
// The bus-load planner: every frame a running configuration puts on each of its buses (each
// drive's own, from Drive::planned_frames, plus the bus's SYNC and the daemon's heartbeat), the
// bus time they take per control cycle and the share of the bus's time, at the bus's bit rates.
// The config loader refuses a config whose worst case exceeds buses.<name>.max_load_percent;
// `servoloopd --check` prints the table. docs/can.md "Bus load" gives the formulas.
#include <string>
#include <vector>

#include "servoloop/can/bus_load.hpp"

namespace servoloop::daemon {

struct Config;
struct BusConfig;

struct BusPlan {
  std::string bus;                        ///< the bus's name
  can::BitRates rates;
  std::vector<can::PlannedFrame> frames;  ///< what each says: "<joint>: <frame>", or "bus: ..."
  std::vector<std::string> joints;        ///< the joints on it, in file order
  can::BusLoad load;
};

/// Whether the bus carries a CANopen SYNC each cycle (a protocol on it needs one, or sync = true).
bool bus_sends_sync(const Config& config, const BusConfig& bus);

/// Period of the daemon's CANopen heartbeat on the bus [ms]: a third of the shortest command
/// timeout of the drives that consume it; 0 = none.
std::uint32_t bus_heartbeat_ms(const Config& config, const BusConfig& bus);

/// The plan of one bus of the config (its joints' drives are made to ask them; set-up time).
BusPlan plan_bus(const Config& config, const BusConfig& bus);

/// The plans as a text table, one block per bus.
std::string bus_plan_table(const std::vector<BusPlan>& plans, double rate_hz);

}  // namespace servoloop::daemon
