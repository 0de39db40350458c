#pragma once
// The controller table: one row per `controller.type`, saying which schema table holds its keys,
// whether a group may run it, how its keys are read, written as JSON and turned into the
// control::Controller the loop runs. The reader, the JSON export, the factories and the docs all
// dispatch through it; a new controller type is its own read/json/make functions plus one row.
#include <memory>
#include <nlohmann/json.hpp>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "servoloop/control/controller.hpp"
#include "servoloop/daemon/config.hpp"

namespace servoloop::daemon::detail {

class TableReader;

/// What a controller factory knows of the joints it runs, in the controller's order.
struct ControllerJoints {
  double rate_hz = 1000.0;            ///< loop rate [Hz]
  std::vector<double> torque_limits;  ///< each joint's torque_limit [N m]
};

using Json = nlohmann::ordered_json;  // schema order

/// One controller type.
struct ControllerKind {
  ControllerType type;
  std::string_view name;   ///< `controller.type` value
  std::string_view table;  ///< schema table of its keys ("joints.<name>.controller", "<controller>", ...)
  bool group_allowed;      ///< a [groups.<name>] may run it (pid: single joints only)
  /// Reads the keys of its table into c (the type is already set) for `joints`, the joints it
  /// runs in its order (each read up to its controller; a reader may set their drive_control).
  void (*read)(const TableReader& r, ControllerConfig& c, std::span<JointConfig* const> joints);
  /// The keys after "type" as JSON.
  void (*to_json)(const ControllerConfig& c, Json& out);
  /// The controller the loop runs (set-up time; throws ConfigError / Error).
  std::unique_ptr<control::Controller> (*make)(const ControllerConfig& c, const ControllerJoints& joints);
};

/// Every controller type, indexed by ControllerType.
std::span<const ControllerKind> controller_kinds() noexcept;

/// The row of `type`.
const ControllerKind& controller_kind(ControllerType type) noexcept;

/// The `controller.type` names, in ControllerType order.
std::span<const std::string_view> controller_type_names() noexcept;

}  // namespace servoloop::daemon::detail
