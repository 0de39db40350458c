#include "servoloop/daemon/config.hpp"

#include <algorithm>
#include <cstdlib>

namespace servoloop::daemon {
namespace {

template <typename E, std::size_t N>
std::string_view name_of(E value, const std::array<std::string_view, N>& names) noexcept {
  const auto index = static_cast<std::size_t>(value);
  return index < N ? names[index] : std::string_view("?");
}

template <typename T>
const T* find_named(const std::vector<T>& items, std::string_view name) noexcept {
  const auto it = std::find_if(items.begin(), items.end(), [name](const T& t) { return t.name == name; });
  return it != items.end() ? &*it : nullptr;
}

}  // namespace

std::string_view to_string(Protocol value) noexcept { return name_of(value, kProtocolNames); }
std::string_view to_string(ControllerType value) noexcept { return name_of(value, kControllerTypeNames); }
std::string_view to_string(ObserverType value) noexcept { return name_of(value, kObserverTypeNames); }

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
