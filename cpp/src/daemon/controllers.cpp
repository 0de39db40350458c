// The controller table: pid, state feedback (given, lqr, place) and the rigid-body controllers
// (computed_torque, gravity_pd): how each reads its keys, writes them as JSON and is made.
#include "daemon/controllers.hpp"

#include <algorithm>
#include <array>

#include "daemon/config_visitors.hpp"
#include "servoloop/control/drive_side_controller.hpp"
#include "servoloop/control/pid_controller.hpp"
#include "servoloop/control/state_feedback_controller.hpp"
#include "servoloop/core/error.hpp"
#include "servoloop/dynamics/joint_controllers.hpp"
#include "servoloop/dynamics/model.hpp"
#include "servoloop/dynamics/rigid_body_dynamics.hpp"
#include "servoloop/lti/place.hpp"
#include "servoloop/lti/riccati.hpp"

namespace servoloop::daemon::detail {
namespace {

// --- pid ---------------------------------------------------------------------------------------

void warn_about_pid(const TableReader& r, const control::PidJointOptions& p) {
  if (p.tt > 0.0 && p.anti_windup != AntiWindup::kBackCalculation) {
    r.warn("tt", "has no effect unless anti_windup = \"back_calculation\"");
  }
  if (p.derivative == DerivativeMode::kFiltered && p.tf == 0.0 && p.kd > 0.0) {
    r.warn("derivative", "position is differentiated without a filter (tf = 0): kd amplifies "
                         "encoder noise by kd * rate_hz");
  }
  if (r.find("derivative_window") != nullptr && p.derivative != DerivativeMode::kMovingAverage) {
    r.warn("derivative_window", "has no effect unless derivative = \"moving_average\"");
  }
}

// The joints' names, in the controller's order.
std::vector<std::string> names_of(std::span<JointConfig* const> joints) {
  std::vector<std::string> names;
  for (const JointConfig* j : joints) names.push_back(j->name);
  return names;
}

void read_pid(const TableReader& r, ControllerConfig& c, std::span<JointConfig* const>) {
  read_described(r, c.pid);
  warn_about_pid(r, c.pid);
}

void pid_json(const ControllerConfig& c, Json& out) { write_described(c.pid, out); }

std::unique_ptr<control::Controller> make_pid(const ControllerConfig& c, const ControllerJoints& joints) {
  control::PidControllerOptions options;
  options.dt_s = 1.0 / joints.rate_hz;
  for (const double limit : joints.torque_limits) {
    control::PidJointOptions joint = c.pid;
    joint.torque_limit_nm = limit;
    options.joints.push_back(joint);
  }
  return std::make_unique<control::PidController>(options);
}

// --- state feedback: given gain, lqr, place --------------------------------------------------

// Keys of the state-feedback table each type needs; the others have no effect.
struct FeedbackKeys {
  ControllerType type;
  std::array<std::string_view, 4> needs;
};
constexpr std::array kFeedbackKeys{
    FeedbackKeys{ControllerType::kStateFeedback, {"gain", "", "", ""}},
    FeedbackKeys{ControllerType::kLqr, {"a", "b", "q", "r"}},
    FeedbackKeys{ControllerType::kPlace, {"a", "b", "poles", ""}},
};

// Reports a missing key the type needs; warns about given keys it ignores. True when all present.
bool check_feedback_keys(const TableReader& r, ControllerType type) {
  const auto& needs = std::find_if(kFeedbackKeys.begin(), kFeedbackKeys.end(),
                                   [&](const FeedbackKeys& k) { return k.type == type; })->needs;
  bool complete = true;
  for (const std::string_view key : {"gain", "a", "b", "q", "r", "poles"}) {
    const bool needed = std::find(needs.begin(), needs.end(), key) != needs.end();
    const bool given = r.find(key, false) != nullptr;
    if (needed && !given) {
      r.ctx().diag.error(r.where(), r.key_path(key),
                         "required for type " + quote(to_string(type)) + "; expected " + describe(r.spec(key).rule));
      complete = false;
    } else if (!needed && given) {
      r.warn(key, "has no effect for type " + quote(to_string(type)));
    }
  }
  return complete;
}

// lqr / place: K from the model now, so an impossible design is a config error, not a fault.
void design_gain(const TableReader& r, StateFeedbackConfig& f, ControllerType type) {
  try {
    if (type == ControllerType::kLqr) {
      f.gain = lti::lqr(f.a, f.b, f.q, f.r).K;
    } else {
      lti::ComplexVector poles(static_cast<Eigen::Index>(f.poles.size()));
      for (std::size_t i = 0; i < f.poles.size(); ++i) poles(static_cast<Eigen::Index>(i)) = f.poles[i];
      f.gain = lti::place(f.a, f.b, poles);
    }
  } catch (const Error& e) {
    r.ctx().diag.error(r.where(), r.key_path("type"), std::string(to_string(type)) + " design failed: " + e.what());
  }
}

void read_state_feedback(const TableReader& r, ControllerConfig& c, std::span<JointConfig* const> joints) {
  const auto n = static_cast<Eigen::Index>(std::max<std::size_t>(joints.size(), 1));
  StateFeedbackConfig& f = c.state_feedback;
  if (!check_feedback_keys(r, c.type)) return;
  if (c.type == ControllerType::kStateFeedback) {
    r.read_matrix("gain", n, 2 * n, f.gain);
    return;
  }
  bool ok = r.read_matrix("a", 2 * n, 2 * n, f.a);
  ok = r.read_matrix("b", 2 * n, n, f.b) && ok;
  if (c.type == ControllerType::kLqr) {
    ok = r.read_matrix("q", 2 * n, 2 * n, f.q) && ok;
    ok = r.read_matrix("r", n, n, f.r) && ok;
  } else {
    ok = r.read_poles("poles", static_cast<std::size_t>(2 * n), f.poles) && ok;
  }
  if (ok) design_gain(r, f, c.type);
}

Json matrix_json(const Eigen::MatrixXd& m) {
  Json rows = Json::array();
  for (Eigen::Index i = 0; i < m.rows(); ++i) {
    Json row = Json::array();
    for (Eigen::Index j = 0; j < m.cols(); ++j) row.push_back(m(i, j));
    rows.push_back(std::move(row));
  }
  return rows;
}

void state_feedback_json(const ControllerConfig& c, Json& out) {
  const StateFeedbackConfig& f = c.state_feedback;
  out["gain"] = matrix_json(f.gain);
  if (c.type == ControllerType::kStateFeedback) return;
  out["a"] = matrix_json(f.a);
  out["b"] = matrix_json(f.b);
  if (c.type == ControllerType::kLqr) {
    out["q"] = matrix_json(f.q);
    out["r"] = matrix_json(f.r);
  } else {
    Json poles = Json::array();
    for (const auto& z : f.poles) poles.push_back(z.imag() == 0.0 ? Json(z.real()) : Json{z.real(), z.imag()});
    out["poles"] = std::move(poles);
  }
}

std::unique_ptr<control::Controller> make_state_feedback(const ControllerConfig& c, const ControllerJoints& joints) {
  return std::make_unique<control::StateFeedbackController>(c.state_feedback.gain, joints.torque_limits);
}

// --- rigid-body model from a URDF: computed_torque, gravity_pd -------------------------------

// The URDF must load and its moving joints be the controller's joints, in order.
void check_urdf(const TableReader& r, const DynamicsControllerConfig& d, const std::vector<std::string>& names) {
  std::vector<std::string> urdf_joints;
  try {
    urdf_joints = dynamics::Model::from_urdf_file(d.urdf.string()).joint_names();
  } catch (const Error& e) {
    r.ctx().diag.error(r.find("urdf")->source(), r.key_path("urdf"), e.what());
    return;
  }
  const std::vector<std::string>& wanted = d.urdf_joints.empty() ? names : d.urdf_joints;
  if (urdf_joints == wanted) return;
  std::vector<std::string_view> have(urdf_joints.begin(), urdf_joints.end());
  std::vector<std::string_view> want(wanted.begin(), wanted.end());
  r.ctx().diag.error(r.find("urdf")->source(), r.key_path("urdf"),
                     "the URDF's moving joints are " + join_list(have, true) + " but the controller's joints are " +
                         join_list(want, true) + "; list them in the URDF's order (or map them with urdf_joints)");
}

// urdf, urdf_joints and gravity; true when a URDF is given (and then checked against the joints).
bool read_model_keys(const TableReader& r, DynamicsControllerConfig& d, const std::vector<std::string>& names) {
  const std::size_t n = names.size();
  std::string urdf;
  const bool have_urdf = r.read("urdf", urdf);
  if (have_urdf) d.urdf = r.ctx().resolve(urdf);
  r.read_numbers("gravity", 3, d.gravity);
  if (r.read_names("urdf_joints", d.urdf_joints) && d.urdf_joints.size() != n) {
    r.reject("urdf_joints", *r.find("urdf_joints"), std::to_string(n) + " names, one per joint");
    d.urdf_joints.clear();
  }
  if (have_urdf && !names.empty()) check_urdf(r, d, names);
  return have_urdf;
}

void read_dynamics(const TableReader& r, ControllerConfig& c, std::span<JointConfig* const> joints) {
  DynamicsControllerConfig& d = c.dynamics;
  const std::vector<std::string> names = names_of(joints);
  r.read_numbers("kp", names.size(), d.kp);
  r.read_numbers("kd", names.size(), d.kd);
  read_model_keys(r, d, names);
}

void dynamics_json(const ControllerConfig& c, Json& out) {
  const DynamicsControllerConfig& d = c.dynamics;
  out["urdf"] = d.urdf.string();
  out["kp"] = d.kp;
  out["kd"] = d.kd;
  out["urdf_joints"] = d.urdf_joints;
  out["gravity"] = d.gravity;
}

Eigen::VectorXd as_vector(const std::vector<double>& v) {
  return Eigen::Map<const Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(v.size()));
}

std::unique_ptr<control::Controller> make_model_based(const ControllerConfig& c, const ControllerJoints& joints) {
  dynamics::Model model = dynamics::Model::from_urdf_file(c.dynamics.urdf.string());
  model.set_gravity(dynamics::Vector3(c.dynamics.gravity[0], c.dynamics.gravity[1], c.dynamics.gravity[2]));
  const Eigen::VectorXd kp = as_vector(c.dynamics.kp), kd = as_vector(c.dynamics.kd);
  const Eigen::VectorXd limits = as_vector(joints.torque_limits);
  if (c.type == ControllerType::kComputedTorque) {
    return std::make_unique<dynamics::ComputedTorqueController>(std::move(model), kp, kd, limits);
  }
  return std::make_unique<dynamics::GravityPdController>(std::move(model), kp, kd, limits);
}

// --- drive-side control: drive_position, drive_velocity ---------------------------------------

CommandMode mode_of(ControllerType type) noexcept {
  return type == ControllerType::kDrivePosition ? CommandMode::kPosition : CommandMode::kVelocity;
}

// What a protocol's check found, at the controller's key or at the joint's own limit key.
void report_control_problems(const TableReader& r, const JointConfig& j, const drivers::ControlProblem& p) {
  const bool joint_key = p.key == "torque_limit" || p.key == "velocity_limit";
  const std::string path = joint_key ? "joints." + j.name + "." + p.key : r.key_path(p.key);
  const toml::node* at = joint_key ? nullptr : r.find(p.key, false);
  std::string message = p.message;
  if (!joint_key) message = "joint " + quote(j.name) + " (" + std::string(j.protocol->name) + "): " + message;
  r.ctx().diag.error(at != nullptr ? at->source() : r.where(), path, message);
}

void read_drive_side(const TableReader& r, ControllerConfig& c, std::span<JointConfig* const> joints) {
  DynamicsControllerConfig& d = c.dynamics;
  DriveSideConfig& s = c.drive_side;
  const std::vector<std::string> names = names_of(joints);
  const std::size_t n = names.size();
  r.read_numbers("kp", n, d.kp);
  r.read_numbers("kd", n, d.kd);
  r.read_numbers("ki", n, s.ki);
  r.read_choice("feedforward", s.feedforward);
  const bool have_urdf = read_model_keys(r, d, names);
  const std::string_view ff = control::kFeedforwardNames[static_cast<std::size_t>(s.feedforward)];
  if (s.feedforward != control::Feedforward::kNone && !have_urdf && r.find("urdf", false) == nullptr) {
    r.ctx().diag.error(r.where(), r.key_path("urdf"), "required with feedforward = " + quote(ff) + ": the arm's model");
  }
  if (s.feedforward == control::Feedforward::kNone && have_urdf) {
    r.warn("urdf", "has no effect with feedforward = \"none\"");
  }
  auto at = [](const std::vector<double>& v, std::size_t k) { return k < v.size() ? v[k] : 0.0; };
  for (std::size_t k = 0; k < joints.size(); ++k) {
    JointConfig& j = *joints[k];
    j.drive_control = {mode_of(c.type), at(d.kp, k), at(d.kd, k), at(s.ki, k)};
    if (j.protocol == nullptr || j.protocol->check_control == nullptr) continue;
    const drivers::DriveSpec spec{j.node_id, j.model, j.drive, 127, j.drive_control};
    for (const drivers::ControlProblem& p :
         j.protocol->check_control(spec, {j.torque_limit_nm, j.velocity_limit_rad_s})) {
      report_control_problems(r, j, p);
    }
  }
}

void drive_side_json(const ControllerConfig& c, Json& out) {
  const DynamicsControllerConfig& d = c.dynamics;
  out["feedforward"] = control::kFeedforwardNames[static_cast<std::size_t>(c.drive_side.feedforward)];
  out["kp"] = d.kp;
  out["kd"] = d.kd;
  out["ki"] = c.drive_side.ki;
  out["urdf"] = d.urdf.empty() ? Json(nullptr) : Json(d.urdf.string());
  out["urdf_joints"] = d.urdf_joints;
  out["gravity"] = d.gravity;
}

std::unique_ptr<control::Controller> make_drive_side(const ControllerConfig& c, const ControllerJoints& joints) {
  const DynamicsControllerConfig& d = c.dynamics;
  const CommandMode mode = mode_of(c.type);
  std::vector<control::DriveSideJoint> per_joint;
  for (std::size_t k = 0; k < joints.torque_limits.size(); ++k) {
    const double kp = k < d.kp.size() ? d.kp[k] : 0.0;
    const double kd = k < d.kd.size() ? d.kd[k] : 0.0;
    per_joint.push_back({kp, kd, joints.torque_limits[k]});
  }
  std::unique_ptr<control::InverseDynamicsModel> model;
  if (c.drive_side.feedforward != control::Feedforward::kNone) {
    dynamics::Model m = dynamics::Model::from_urdf_file(d.urdf.string());
    m.set_gravity(dynamics::Vector3(d.gravity[0], d.gravity[1], d.gravity[2]));
    model = std::make_unique<dynamics::RigidBodyDynamics>(std::move(m));
  }
  return std::make_unique<control::DriveSideController>(mode, std::move(per_joint), c.drive_side.feedforward,
                                                        std::move(model));
}

// --- the table ----------------------------------------------------------------------------------

constexpr std::string_view kPidTable = "joints.<name>.controller";
constexpr std::string_view kFeedbackTable = "<controller>";
constexpr std::string_view kDynamicsTable = "<dynamics controller>";
constexpr std::string_view kDriveSideTable = "<drive controller>";

constexpr std::array kKinds{
    ControllerKind{ControllerType::kPid, "pid", kPidTable, false, read_pid, pid_json, make_pid},
    ControllerKind{ControllerType::kStateFeedback, "state_feedback", kFeedbackTable, true, read_state_feedback,
                   state_feedback_json, make_state_feedback},
    ControllerKind{ControllerType::kLqr, "lqr", kFeedbackTable, true, read_state_feedback, state_feedback_json,
                   make_state_feedback},
    ControllerKind{ControllerType::kPlace, "place", kFeedbackTable, true, read_state_feedback,
                   state_feedback_json, make_state_feedback},
    ControllerKind{ControllerType::kComputedTorque, "computed_torque", kDynamicsTable, true, read_dynamics,
                   dynamics_json, make_model_based},
    ControllerKind{ControllerType::kGravityPd, "gravity_pd", kDynamicsTable, true, read_dynamics, dynamics_json,
                   make_model_based},
    ControllerKind{ControllerType::kDrivePosition, "drive_position", kDriveSideTable, true, read_drive_side,
                   drive_side_json, make_drive_side},
    ControllerKind{ControllerType::kDriveVelocity, "drive_velocity", kDriveSideTable, true, read_drive_side,
                   drive_side_json, make_drive_side},
};

constexpr bool rows_in_enum_order() {
  for (std::size_t i = 0; i < kKinds.size(); ++i) {
    if (static_cast<std::size_t>(kKinds[i].type) != i) return false;
  }
  return true;
}
static_assert(rows_in_enum_order(), "controller_kinds() is indexed by ControllerType");

constexpr std::array<std::string_view, kKinds.size()> kNames = [] {
  std::array<std::string_view, kKinds.size()> names{};
  for (std::size_t i = 0; i < kKinds.size(); ++i) names[i] = kKinds[i].name;
  return names;
}();

}  // namespace

std::span<const ControllerKind> controller_kinds() noexcept { return kKinds; }

const ControllerKind& controller_kind(ControllerType type) noexcept {
  const auto i = static_cast<std::size_t>(type);
  return kKinds[i < kKinds.size() ? i : 0];
}

std::span<const std::string_view> controller_type_names() noexcept { return kNames; }

}  // namespace servoloop::daemon::detail
