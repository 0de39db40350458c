#pragma once
// Setup-time validation shared by the buses (throws CanError; never on the real-time path).
#include <span>
#include <string_view>

#include "servoloop/can/bus.hpp"

namespace servoloop::can::detail {

/// Throws CanError naming `where` and the first filter whose id does not fit its id width.
void check_filters(std::span<const Filter> filters, std::string_view where);

}  // namespace servoloop::can::detail
