#include "servoloop/can/bus.hpp"

#include "servoloop/core/error.hpp"

namespace servoloop::can {

std::string_view to_string(BusState s) noexcept {
  switch (s) {
    case BusState::kOk: return "ok";
    case BusState::kWarning: return "warning";
    case BusState::kPassive: return "passive";
    case BusState::kBusOff: return "bus_off";
    case BusState::kDown: return "down";
  }
  return "unknown";
}

void Bus::reopen() { throw CanError("this bus cannot be reopened (only SocketCanBus and decorators of it can)"); }

}  // namespace servoloop::can
