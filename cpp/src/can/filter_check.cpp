#include "can/filter_check.hpp"

#include <cstdio>
#include <string>

#include "servoloop/core/error.hpp"

namespace servoloop::can::detail {

void check_filters(std::span<const Filter> filters, std::string_view where) {
  for (std::size_t i = 0; i < filters.size(); ++i) {
    const Filter& f = filters[i];
    if (f.is_valid()) continue;
    char id[16];
    std::snprintf(id, sizeof(id), "0x%X", f.id);
    throw CanError("CAN filter " + std::to_string(i) + " on " + std::string(where) + ": id " + id +
                   " does not fit a " + (f.extended ? "29" : "11") +
                   "-bit identifier (set extended=true for ids above 0x7FF)");
  }
}

}  // namespace servoloop::can::detail
