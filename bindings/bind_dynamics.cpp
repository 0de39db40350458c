// servoloop._core.dynamics: rigid-body models, the recursive algorithms and model-based
// controllers. Thin: the free functions allocate a Data per call and return numpy arrays; sizes
// are checked here (ConfigError) so that the C++ NaN convention never reaches Python.
#include <pybind11/eigen.h>
#include <pybind11/functional.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <memory>
#include <optional>
#include <string>
#include <variant>

#include "bind.hpp"
#include "servoloop/core/error.hpp"
#include "servoloop/dynamics/algorithms.hpp"
#include "servoloop/dynamics/controllers.hpp"
#include "servoloop/dynamics/feedback_linearization.hpp"
#include "servoloop/dynamics/rigid_body_dynamics.hpp"

namespace py = pybind11;
using namespace py::literals;

namespace servoloop::bindings {
namespace {

using namespace servoloop::dynamics;
using Vec = Eigen::VectorXd;
using LinkRef = std::variant<std::size_t, std::string>;
// A per-joint (or per-input) value: one number for all, or one entry each.
using PerJoint = std::variant<double, Vec>;

Vec sized(const Model& m, const Vec& v, const char* name) {
  if (v.size() != static_cast<Eigen::Index>(m.nv())) {
    throw ConfigError(std::string("dynamics: ") + name + " has " + std::to_string(v.size()) +
                      " entries, the model has nv = " + std::to_string(m.nv()));
  }
  return v;
}

// value broadcast to n entries (a scalar) or checked to have n (an array).
Vec broadcast(const PerJoint& value, Eigen::Index n, const char* name, const char* what) {
  if (const double* scalar = std::get_if<double>(&value)) return Vec::Constant(n, *scalar);
  const Vec& v = std::get<Vec>(value);
  if (v.size() != n) {
    throw ConfigError(std::string("dynamics: ") + name + " has " + std::to_string(v.size()) +
                      " entries, expected a number or " + std::to_string(n) + " (" + what + ")");
  }
  return v;
}

Vec per_joint(const Model& m, const PerJoint& value, const char* name) {
  return broadcast(value, static_cast<Eigen::Index>(m.nv()), name, "model.nv");
}

std::size_t link_of(const Model& m, const LinkRef& link) {
  if (const auto* name = std::get_if<std::string>(&link)) return m.link_index(*name);
  const std::size_t i = std::get<std::size_t>(link);
  if (i >= m.links().size()) {
    throw ConfigError("dynamics: link index " + std::to_string(i) + " out of range (" +
                      std::to_string(m.links().size()) + " links)");
  }
  return i;
}

Vec limits(const Model& m, double JointLimits::*field) {
  Vec out(static_cast<Eigen::Index>(m.nv()));
  for (std::size_t i = 0; i < m.nv(); ++i) out[static_cast<Eigen::Index>(i)] = m.bodies()[i].limits.*field;
  return out;
}

void bind_model(py::module_& d) {
  py::enum_<JointType>(d, "JointType")
      .value("revolute", JointType::kRevolute)
      .value("continuous", JointType::kContinuous)
      .value("prismatic", JointType::kPrismatic)
      .value("fixed", JointType::kFixed);
  py::class_<Model>(d, "Model", "fixed-base rigid-body tree: links, joints (one coordinate each), gravity")
      .def(py::init<std::string>(), "root_link"_a = "base_link")
      .def_static("from_urdf", [](const std::string& text) { return Model::from_urdf(text); }, "text"_a,
                  "parse URDF text; ConfigError names the element at fault")
      .def_static("from_urdf_file", &Model::from_urdf_file, "path"_a)
      .def(
          "add_link",
          [](Model& m, const std::string& name, const std::string& parent, const std::string& joint,
             JointType type, const Vector3& xyz, const Vector3& rpy, const Vector3& axis, double mass,
             const Vector3& com, const Matrix3& inertia, double lower, double upper, double velocity,
             double effort) {
            m.add_link(LinkSpec{name, parent,
                                JointSpec{joint, type, Transform::from_xyz_rpy(xyz, rpy), axis,
                                          JointLimits{lower, upper, velocity, effort}},
                                InertialSpec{mass, com, inertia}});
          },
          "name"_a, "parent"_a, "joint"_a, "type"_a = JointType::kRevolute, "xyz"_a = Vector3::Zero(),
          "rpy"_a = Vector3::Zero(), "axis"_a = Vector3::UnitZ(), "mass"_a = 0.0, "com"_a = Vector3::Zero(),
          "inertia"_a = Matrix3::Zero(), "lower"_a = -INFINITY, "upper"_a = INFINITY, "velocity"_a = INFINITY,
          "effort"_a = INFINITY,
          "add a link below `parent` through joint `joint`: origin xyz [m] / rpy [rad], axis, mass [kg], "
          "com [m] and inertia about it [kg m^2] in the link frame, limits [rad|m, rad/s|m/s, N m|N]")
      .def_property_readonly("nv", &Model::nv, "number of coordinates (moving joints)")
      .def_property_readonly("joint_names", &Model::joint_names)
      .def_property_readonly("link_names",
                             [](const Model& m) {
                               std::vector<std::string> names;
                               for (const Link& l : m.links()) names.push_back(l.name);
                               return names;
                             })
      .def_property_readonly("joint_types",
                             [](const Model& m) {
                               std::vector<JointType> t;
                               for (const Body& b : m.bodies()) t.push_back(b.type);
                               return t;
                             })
      .def("link_index", &Model::link_index, "name"_a)
      .def_property("gravity", &Model::gravity, &Model::set_gravity, "[m/s^2] in the base frame")
      .def_property_readonly("lower_limits", [](const Model& m) { return limits(m, &JointLimits::lower); })
      .def_property_readonly("upper_limits", [](const Model& m) { return limits(m, &JointLimits::upper); })
      .def_property_readonly("velocity_limits", [](const Model& m) { return limits(m, &JointLimits::velocity); })
      .def_property_readonly("effort_limits", [](const Model& m) { return limits(m, &JointLimits::effort); })
      .def("__repr__", [](const Model& m) {
        return "<Model nv=" + std::to_string(m.nv()) + " links=" + std::to_string(m.links().size()) + ">";
      });
}

void bind_algorithms(py::module_& d) {
  d.def("rnea", [](const Model& m, const Vec& q, const Vec& qd, const Vec& qdd) {
        Data data(m);
        return Vec(rnea(m, data, sized(m, q, "q"), sized(m, qd, "qd"), sized(m, qdd, "qdd")));
      }, "model"_a, "q"_a, "qd"_a, "qdd"_a, "inverse dynamics tau = M qdd + C qd + g [N m|N]");
  d.def("crba", [](const Model& m, const Vec& q) {
        Data data(m);
        return Eigen::MatrixXd(crba(m, data, sized(m, q, "q")));
      }, "model"_a, "q"_a, "joint-space inertia matrix M(q), symmetric");
  d.def("aba", [](const Model& m, const Vec& q, const Vec& qd, const Vec& tau) {
        Data data(m);
        return Vec(aba(m, data, sized(m, q, "q"), sized(m, qd, "qd"), sized(m, tau, "tau")));
      }, "model"_a, "q"_a, "qd"_a, "tau"_a, "forward dynamics qdd [rad/s^2|m/s^2]");
  d.def("gravity", [](const Model& m, const Vec& q) {
        Data data(m);
        return Vec(gravity(m, data, sized(m, q, "q")));
      }, "model"_a, "q"_a, "generalized gravity g(q) [N m|N]");
  d.def("nonlinear_effects", [](const Model& m, const Vec& q, const Vec& qd) {
        Data data(m);
        return Vec(nonlinear_effects(m, data, sized(m, q, "q"), sized(m, qd, "qd")));
      }, "model"_a, "q"_a, "qd"_a, "C(q, qd) qd + g(q) [N m|N]");
  d.def("coriolis_matrix", [](const Model& m, const Vec& q, const Vec& qd) {
        Data data(m);
        return Eigen::MatrixXd(coriolis_matrix(m, data, sized(m, q, "q"), sized(m, qd, "qd")));
      }, "model"_a, "q"_a, "qd"_a, "Christoffel-consistent C(q, qd): dM/dt - 2C skew");
  d.def("forward_kinematics", [](const Model& m, const Vec& q) {
        Data data(m);
        forward_kinematics(m, data, sized(m, q, "q"));
        std::vector<Eigen::Matrix4d> out;
        for (const Transform& t : data.link_placements) out.push_back(t.matrix());
        return out;
      }, "model"_a, "q"_a, "4x4 placement of every link frame in the base frame, in link order");
  d.def("frame_placement", [](const Model& m, const Vec& q, const LinkRef& link) {
        Data data(m);
        const std::size_t l = link_of(m, link);
        forward_kinematics(m, data, sized(m, q, "q"));
        return data.link_placements[l].matrix();
      }, "model"_a, "q"_a, "link"_a, "4x4 placement of one link (name or index) in the base frame");
  d.def("frame_jacobian", [](const Model& m, const Vec& q, const LinkRef& link) {
        Data data(m);
        Matrix6X j(6, static_cast<Eigen::Index>(m.nv()));
        frame_jacobian(m, data, sized(m, q, "q"), link_of(m, link), j);
        return Eigen::MatrixXd(j);
      }, "model"_a, "q"_a, "link"_a,
      "6 x nv Jacobian at the link origin, world-aligned axes (LOCAL_WORLD_ALIGNED), rows [v; w]");
}

void bind_controllers(py::module_& d) {
  py::class_<ComputedTorque>(d, "ComputedTorque",
                             "tau = M(q)(qdd_d + Kd e' + Kp e) + C qd + g: error poles of s^2 + Kd s + Kp")
      .def(py::init([](Model m, const PerJoint& kp, const PerJoint& kd) {
             Vec p = per_joint(m, kp, "kp"), d = per_joint(m, kd, "kd");
             return std::make_unique<ComputedTorque>(std::move(m), std::move(p), std::move(d));
           }),
           "model"_a, "kp"_a, "kd"_a, "kp [1/s^2], kd [1/s]: one number for every joint or one per joint")
      .def("update", [](ComputedTorque& c, const Vec& q, const Vec& qd, const Vec& q_d, const Vec& qd_d,
                        const Vec& qdd_d) { return Vec(c.update(q, qd, q_d, qd_d, qdd_d)); },
           "q"_a, "qd"_a, "q_d"_a, "qd_d"_a, "qdd_d"_a, "torque [N m|N]; zeros and ok=False on bad input")
      .def_property_readonly("ok", &ComputedTorque::ok);
  py::class_<GravityPd>(d, "GravityPd", "tau = g(q) + Kp (q_d - q) + Kd (qd_d - qd)")
      .def(py::init([](Model m, const PerJoint& kp, const PerJoint& kd) {
             Vec p = per_joint(m, kp, "kp"), d = per_joint(m, kd, "kd");
             return std::make_unique<GravityPd>(std::move(m), std::move(p), std::move(d));
           }),
           "model"_a, "kp"_a, "kd"_a,
           "kp [N m/rad|N/m], kd [N m s/rad|N s/m]: one number for every joint or one per joint")
      .def("update", [](GravityPd& c, const Vec& q, const Vec& qd, const Vec& q_d, const Vec& qd_d) {
             return Vec(c.update(q, qd, q_d, qd_d));
           }, "q"_a, "qd"_a, "q_d"_a, "qd_d"_a)
      .def_property_readonly("ok", &GravityPd::ok);
  py::class_<RigidBodyDynamics, control::InverseDynamicsModel>(
      d, "RigidBodyDynamics", "InverseDynamicsModel for servoloop.trajectory.feedforward: tau = rnea(q, qd, qdd)")
      .def(py::init<Model>(), "model"_a);

  py::enum_<LinearizationStatus>(d, "LinearizationStatus")
      .value("ok", LinearizationStatus::kOk)
      .value("saturated", LinearizationStatus::kSaturated)
      .value("singular", LinearizationStatus::kSingular)
      .value("bad_input", LinearizationStatus::kBadInput);
  struct PyFl {
    std::shared_ptr<std::optional<py::error_already_set>> error = std::make_shared<std::optional<py::error_already_set>>();
    std::optional<FeedbackLinearization> fl;
  };
  py::class_<PyFl>(d, "FeedbackLinearization",
                   "u = g(x)^-1 (v - f(x)) for y' = f(x) + g(x) u; u = 0 and status singular when g is near singular")
      .def(py::init([](Eigen::Index n, Eigen::Index m, py::function f, py::function g, double min_sv,
                       double max_cond, const std::optional<PerJoint>& u_max) {
             PyFl p;
             auto err = p.error;
             // Python exceptions cannot cross the noexcept update(): poison the value, keep the
             // exception, re-raise it after update() returns.
             auto drift = [f, err](const Eigen::Ref<const Vec>& x, Eigen::Ref<Vec> out) {
               try {
                 out = f(Vec(x)).cast<Vec>();
               } catch (py::error_already_set& e) {
                 *err = std::move(e);
                 out.setConstant(NAN);
               } catch (const py::cast_error&) {
                 out.setConstant(NAN);
               }
             };
             auto input = [g, err](const Eigen::Ref<const Vec>& x, Eigen::Ref<Eigen::MatrixXd> out) {
               try {
                 out = g(Vec(x)).cast<Eigen::MatrixXd>();
               } catch (py::error_already_set& e) {
                 *err = std::move(e);
                 out.setConstant(NAN);
               } catch (const py::cast_error&) {
                 out.setConstant(NAN);
               }
             };
             Vec bound = u_max ? broadcast(*u_max, m, "u_max", "input_dim") : Vec();
             p.fl.emplace(n, m, drift, input, FeedbackLinearizationParams{min_sv, max_cond, std::move(bound)});
             return p;
           }),
           "state_dim"_a, "input_dim"_a, "f"_a, "g"_a, "min_singular_value"_a = 1e-9, "max_condition"_a = 1e9,
           "u_max"_a = py::none())
      .def("update", [](PyFl& p, const Vec& x, const Vec& v) {
             Vec u = p.fl->update(x, v);
             if (*p.error) {
               py::error_already_set e = std::move(**p.error);
               p.error->reset();
               throw e;
             }
             return u;
           }, "x"_a, "v"_a, "u [units of u]; zeros when status is singular or bad_input")
      .def_property_readonly("status", [](const PyFl& p) { return p.fl->status(); })
      .def_property_readonly("smallest_singular_value", [](const PyFl& p) { return p.fl->smallest_singular_value(); })
      .def_property_readonly("condition", [](const PyFl& p) { return p.fl->condition(); });
}

}  // namespace

void bind_dynamics(py::module_& m) {
  py::module_ d = m.def_submodule("dynamics", "rigid-body dynamics, computed torque, feedback linearization");
  bind_model(d);
  bind_algorithms(d);
  bind_controllers(d);
}

}  // namespace servoloop::bindings
