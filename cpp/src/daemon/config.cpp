#include "servoloop/daemon/config.hpp"

#include <algorithm>
#include <cstdlib>

#include "daemon/controllers.hpp"

namespace servoloop::daemon {
namespace {

template <typename T>
const T* find_named(const std::vector<T>& items, std::string_view name) noexcept {
  const auto it = std::find_if(items.begin(), items.end(), [name](const T& t) { return t.name == name; });
  return it != items.end() ? &*it : nullptr;
}

}  // namespace

std::string_view to_string(ControllerType value) noexcept { return detail::controller_kind(value).name; }

std::string_view to_string(ObserverType value) noexcept {
  const auto index = static_cast<std::size_t>(value);
  return index < kObserverTypeNames.size() ? kObserverTypeNames[index] : std::string_view("?");
}

std::filesystem::path default_socket_path() {
  const char* runtime_dir = std::getenv("SERVOLOOP_RUNTIME_DIR");
  const std::filesystem::path dir =
      runtime_dir != nullptr && *runtime_dir != '\0' ? runtime_dir : "/run/servoloop";
  return dir / "servoloopd.sock";
}

const JointConfig* Config::find_joint(std::string_view name) const noexcept {
  return find_named(joints, name);
}

const BusConfig* Config::find_bus(std::string_view name) const noexcept {
  return find_named(buses, name);
}

}  // namespace servoloop::daemon
