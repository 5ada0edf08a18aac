// ffsm_kernel: one open-loop pose-tracking run of ffsm_analysis/motion/tracking.py, compiled (issue #13).
//
// One translation unit.  Motion::track does per sample i of a TrajectoryTracker run (tracking
// mode 1, feedback gain 0, zero momentum, minimum-norm redundancy resolution) what the Python
// loop and its block checker do:
//   M = crba(q) (symmetrized), J = the frame Jacobian (LOCAL_WORLD_ALIGNED) of the EE frame,
//   J_bm = -H_b^-1 H_bm (Cholesky of H_b), J* = J [J_bm; I],
//   qdot = J*^T (J* J*^T)^-1 xdot_d (Cholesky of the 6x6 normal matrix),
//   v = [J_bm qdot; qdot], h = nonLinearEffects(q, v),
//   qddot = (qdot_i - qdot_{i-1}) / dt, base acceleration from the base rows of the free-floating
//   dynamics, tau = the joint rows (the Python checker's formula), q <- integrate(q, v dt),
//   Phi_b(t_{i+1}) = ZYX Euler angles of R_b0^T R_b,
// then the constraint families (Checks, built from ffsm_analysis.motion.constraints) in the paper's
// order.  With early exit the run ends at the sample of the first violation, as the Python loop
// does (its block checks find the same sample), so the violation and the arrays are its own.
// The pinocchio::Model is a pin.Model of the Python side: the private copy that the tracker's
// run workspace owns (ffsm_analysis.motion.backend.RunData; each run writes its payload-fused last link
// there, never into the system's shared model), reached through boost.python's converter
// registry, so nothing of the model is copied here and the call sequence runs against the same
// libpinocchio the pin wheel ships (its explicit template instantiations: no algorithm is
// compiled here).
#include <cmath>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>
#include <algorithm>

#include <Eigen/Cholesky>
#include <Eigen/Core>

#if __has_include(<pinocchio/multibody/model.hpp>)   // Pinocchio 3 (ros-jazzy-pinocchio)
#include <pinocchio/multibody/data.hpp>
#include <pinocchio/multibody/model.hpp>
#else                                                 // Pinocchio 4 (the pin wheel)
#include <pinocchio/multibody.hpp>
#endif
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/rnea.hpp>

#include <boost/python/converter/registered.hpp>
#include <boost/python/converter/registrations.hpp>
#include <boost/python/converter/from_python.hpp>

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

namespace py = pybind11;
using pinocchio::Data;
using pinocchio::Model;
using Eigen::Dynamic;
using Eigen::RowMajor;

namespace
{

using MatR = Eigen::Matrix<double, Dynamic, Dynamic, RowMajor>;

// A float64, C-contiguous, writeable numpy array of ndim dimensions, used in place (never copied:
// the outputs must land in the caller's arrays).
struct Arr
{
  double * ptr;
  std::int64_t shape[3] = {0, 0, 0};
};

Arr checked(const py::array & a, int ndim, const char * name)
{
  if (!a.dtype().is(py::dtype::of<double>()) || a.ndim() != ndim
      || !(a.flags() & py::array::c_style) || !a.writeable())
    throw py::value_error(std::string("ffsm_kernel: ") + name
                          + " must be a writeable C-contiguous float64 array of ndim "
                          + std::to_string(ndim));
  Arr out{static_cast<double *>(const_cast<void *>(a.data()))};
  for (int d = 0; d < ndim; ++d) out.shape[d] = static_cast<std::int64_t>(a.shape(d));
  return out;
}

Model * model_from(const py::handle & obj)
{
  namespace cv = boost::python::converter;
  void * p = cv::get_lvalue_from_python(obj.ptr(), cv::registered<Model>::converters);
  if (p == nullptr)
  {
    PyErr_Clear();
    throw py::type_error("ffsm_kernel: expected a pinocchio.Model (pin wheel's boost.python type)");
  }
  return static_cast<Model *>(p);
}

// One constraint family of ffsm_analysis.motion.constraints: a quantity of the sample (joint rates,
// joint angles q_{i+1}, base Euler angles Phi_b(t_{i+1}), joint torques, |w_b|), checked on its
// magnitude (|x| - hi) or its range (max(x - hi, lo - x)).
enum Quantity : int { QDOT = 0, Q = 1, EULER = 2, TAU = 3, BASE_RATE = 4 };

struct Family
{
  int quantity;
  bool magnitude;
  bool after_step;
  Eigen::VectorXd lo, hi;
};

class Checks
{
public:
  // families: (quantity, magnitude, after_step, lo, hi) in checking order; q0_conj: the
  // conjugate [x, y, z, w] of the initial base quaternion (Phi_b relative to it).
  Checks(const py::list & families, const py::array_t<double> & q0_conj)
  {
    if (q0_conj.ndim() != 1 || q0_conj.shape(0) != 4)
      throw py::value_error("ffsm_kernel: q0_conj must hold 4 numbers");
    for (int c = 0; c < 4; ++c) q0c[c] = q0_conj.at(c);
    for (const py::handle & item : families)
    {
      const py::tuple t = py::reinterpret_borrow<py::tuple>(item);
      if (t.size() != 5)
        throw py::value_error("ffsm_kernel: a family is (quantity, magnitude, after_step, lo, hi)");
      Family f;
      f.quantity = t[0].cast<int>();
      if (f.quantity < QDOT || f.quantity > BASE_RATE)
        throw py::value_error("ffsm_kernel: unknown constraint quantity");
      f.magnitude = t[1].cast<bool>();
      f.after_step = t[2].cast<bool>();
      f.lo = t[3].cast<Eigen::VectorXd>();
      f.hi = t[4].cast<Eigen::VectorXd>();
      if (f.lo.size() != f.hi.size() || f.hi.size() == 0)
        throw py::value_error("ffsm_kernel: a family's lo and hi must have the same size > 0");
      families_.push_back(std::move(f));
    }
  }

  std::size_t size() const { return families_.size(); }
  double q0c[4];
  std::vector<Family> families_;
};

// ZYX Euler angles of q0^-1 * q (Hamilton product): tracking.py's _relative_euler and
// _euler_zyx_from_quat, term by term.
inline void relative_euler(const double * c, const double * quat, double * out)
{
  const double cx = c[0], cy = c[1], cz = c[2], cw = c[3];
  const double x = quat[0], y = quat[1], z = quat[2], w = quat[3];
  const double rw = cw * w - cx * x - cy * y - cz * z;
  const double rx = cw * x + cx * w + cy * z - cz * y;
  const double ry = cw * y - cx * z + cy * w + cz * x;
  const double rz = cw * z + cx * y - cy * x + cz * w;
  out[0] = std::atan2(2.0 * (rw * rz + rx * ry), 1.0 - 2.0 * (ry * ry + rz * rz));
  out[1] = std::asin(std::min(1.0, std::max(-1.0, 2.0 * (rw * ry - rz * rx))));
  out[2] = std::atan2(2.0 * (rw * rx + ry * rz), 1.0 - 2.0 * (rx * rx + ry * ry));
}

// The kernel's side of a run workspace: its model (borrowed, kept alive) and its own Data.
class Motion
{
public:
  Motion(py::object model, std::int64_t ee_frame)
  : owner_(model), model_(model_from(model)), data_(*model_)
  {
    const Model & m = *model_;
    if (ee_frame < 0 || ee_frame >= static_cast<std::int64_t>(m.nframes))
      throw py::value_error("ffsm_kernel: end-effector frame index out of range");
    if (m.nv < 7 || m.nq != m.nv + 1)
      throw py::value_error("ffsm_kernel: expected a free-flyer root and 1-DOF joints");
    ee_ = static_cast<pinocchio::FrameIndex>(ee_frame);
    nq_ = m.nq;
    nv_ = m.nv;
  }

  // One run from q_state (in: q_0; out: the last state).  Returns (done, singular, sample,
  // family, index, value): the samples simulated, the singular sample or -1 (H_b or J* J*^T not
  // positive definite: nothing of it is written but q), and the first violation (sample i,
  // family order, joint/axis index, the quantity's value; sample -1: none).  early_exit: stop at
  // that sample.
  py::tuple track(const py::array & vel_a, double dt, bool early_exit,
                  const Checks & checks, const py::array & q_a, const py::array & qfull_a,
                  const py::array & v_a, const py::array & qdd_a, const py::array & tau_a,
                  const py::array & euler_a)
  {
    const Arr vel = checked(vel_a, 2, "vel"), q_state = checked(q_a, 1, "q_state");
    const Arr qfull = checked(qfull_a, 2, "qfull"), v_out = checked(v_a, 2, "v");
    const Arr qdd_out = checked(qdd_a, 2, "qdd"), tau_out = checked(tau_a, 2, "tau");
    const Arr eul_out = checked(euler_a, 2, "euler");
    const Model & model = *model_;
    if (model.nv != nv_ || model.nq != nq_)
      throw py::value_error("ffsm_kernel: the model changed shape");
    const std::int64_t k = vel.shape[0];
    const std::int64_t n = nv_ - 6;
    if (vel.shape[1] != 6 || q_state.shape[0] != nq_ || qfull.shape[0] != k
        || qfull.shape[1] != nq_ || v_out.shape[0] != k || v_out.shape[1] != nv_
        || qdd_out.shape[0] != k || qdd_out.shape[1] != n || tau_out.shape[0] != k
        || tau_out.shape[1] != n || eul_out.shape[0] != k || eul_out.shape[1] != 3
        || !(dt > 0.0))
      throw py::value_error("ffsm_kernel: array shapes do not match the model and the path");
    const std::int64_t dims[5] = {n, n, 3, n, 1};
    for (const Family & f : checks.families_)
      if (f.hi.size() != dims[f.quantity])
        throw py::value_error("ffsm_kernel: a constraint family does not match the model");

    Eigen::VectorXd q = Eigen::Map<const Eigen::VectorXd>(q_state.ptr, nq_);
    Eigen::VectorXd v(nv_), step(nv_), q_next(nq_), qd_prev = Eigen::VectorXd::Zero(n);
    Eigen::VectorXd qdd(n), tau(n), qd(n), x;
    // The frame Jacobian: the columns of the joints supporting the EE frame are written every
    // sample, the others stay zero.
    pinocchio::Data::Matrix6x jac = pinocchio::Data::Matrix6x::Zero(6, nv_);
    Eigen::Matrix<double, 6, Dynamic> j_bm(6, n), j_star(6, n);
    Eigen::Matrix<double, 6, 6> a_at;
    Eigen::Matrix<double, 6, 1> y, rhs, a_b;
    Eigen::LLT<Eigen::Matrix<double, 6, 6>> llt_b, llt_a;
    double eul_next[3] = {0.0, 0.0, 0.0}, rate = 0.0;
    std::int64_t singular = -1, v_sample = -1, v_family = -1, v_index = -1, stop = k, i = 0;
    double v_value = 0.0;
    {
      py::gil_scoped_release unlocked;
      for (i = 0; i < stop; ++i)
      {
        Eigen::Map<Eigen::VectorXd>(qfull.ptr + i * nq_, nq_) = q;
#if PINOCCHIO_VERSION_AT_LEAST(4, 0, 0)
        // WORLD convention: crba also leaves the placements oMi and the joint Jacobians data.J,
        // from which getFrameJacobian reads the frame Jacobian without a second kinematics pass
        // (computeFrameJacobian would recompute them).  Checked on the pin wheel (4.1).
        pinocchio::crba(model, data_, Eigen::Ref<const Eigen::VectorXd>(q),
                        pinocchio::Convention::WORLD);
        pinocchio::getFrameJacobian(model, data_, ee_, pinocchio::LOCAL_WORLD_ALIGNED, jac);
#else
        pinocchio::crba(model, data_, Eigen::Ref<const Eigen::VectorXd>(q));
        pinocchio::computeFrameJacobian(model, data_, q, ee_, pinocchio::LOCAL_WORLD_ALIGNED, jac);
#endif
        Eigen::MatrixXd & M = data_.M;
        M.triangularView<Eigen::StrictlyLower>() = M.transpose().triangularView<Eigen::StrictlyLower>();
        llt_b.compute(M.topLeftCorner<6, 6>());
        if (llt_b.info() != Eigen::Success || !llt_b.matrixLLT().allFinite())
        {
          singular = i;
          break;
        }
        j_bm = M.topRightCorner(6, n);
        llt_b.solveInPlace(j_bm);
        j_bm = -j_bm;
        j_star.noalias() = jac.leftCols<6>() * j_bm;
        j_star += jac.rightCols(n);
        a_at.noalias() = j_star * j_star.transpose();
        llt_a.compute(a_at);
        if (llt_a.info() != Eigen::Success || !llt_a.matrixLLT().allFinite())
        {
          singular = i;
          break;
        }
        y = llt_a.solve(Eigen::Map<const Eigen::Matrix<double, 6, 1>>(vel.ptr + i * 6));
        qd.noalias() = j_star.transpose() * y;
        v.head<6>().noalias() = j_bm * qd;
        v.tail(n) = qd;
        Eigen::Map<Eigen::VectorXd>(v_out.ptr + i * nv_, nv_) = v;
        pinocchio::nonLinearEffects(model, data_, Eigen::Ref<const Eigen::VectorXd>(q),
                                    Eigen::Ref<const Eigen::VectorXd>(v));
        const Eigen::VectorXd & h = data_.nle;
        // Joint torques: qddot by backward difference, the base's acceleration from its rows
        // H_b a_b + H_bm qddot + h_b = 0, tau = H_mb a_b + H_m qddot + h_m.
        qdd = (qd - qd_prev) / dt;
        qd_prev = qd;
        rhs.noalias() = M.topRightCorner(6, n) * qdd;
        rhs += h.head<6>();
        a_b = -llt_b.solve(rhs);
        tau = h.tail(n);
        tau.noalias() += M.bottomRightCorner(n, n) * qdd;
        tau.noalias() += M.bottomLeftCorner(n, 6) * a_b;
        Eigen::Map<Eigen::VectorXd>(qdd_out.ptr + i * n, n) = qdd;
        Eigen::Map<Eigen::VectorXd>(tau_out.ptr + i * n, n) = tau;
        const bool has_next = i + 1 < k;
        if (has_next)
        {
          step = v * dt;
          pinocchio::integrate(model, q, step, q_next);
          relative_euler(checks.q0c, q_next.data() + 3, eul_next);
          std::copy(eul_next, eul_next + 3, eul_out.ptr + (i + 1) * 3);
        }
        if (v_sample < 0)
        {
          rate = v.segment<3>(3).norm();
          for (std::size_t fi = 0; fi < checks.families_.size(); ++fi)
          {
            const Family & f = checks.families_[fi];
            if (f.after_step && !has_next) continue;
            const double * xs = f.quantity == QDOT ? qd.data()
                                : f.quantity == Q ? q_next.data() + 7
                                : f.quantity == EULER ? eul_next
                                : f.quantity == TAU ? tau.data() : &rate;
            double worst = 0.0;
            std::int64_t arg = -1;
            for (Eigen::Index j = 0; j < f.hi.size(); ++j)
            {
              const double e = f.magnitude ? std::abs(xs[j]) - f.hi[j]
                                           : std::max(xs[j] - f.hi[j], f.lo[j] - xs[j]);
              if (e > worst)
              {
                worst = e;
                arg = j;
              }
            }
            if (arg >= 0)
            {
              v_sample = i;
              v_family = static_cast<std::int64_t>(fi);
              v_index = arg;
              v_value = xs[arg];
              if (early_exit) stop = i + 1;
              break;
            }
          }
        }
        if (has_next) q.swap(q_next);
      }
    }
    if (singular >= 0) v_sample = -1;
    Eigen::Map<Eigen::VectorXd>(q_state.ptr, nq_) = q;
    const std::int64_t done = singular >= 0 ? singular : i;
    return py::make_tuple(done, singular, v_sample, v_family, v_index, v_value);
  }

private:
  py::object owner_;
  Model * model_;
  Data data_;
  pinocchio::FrameIndex ee_ = 0;
  int nq_ = 0;
  int nv_ = 0;
};

}  // namespace

PYBIND11_MODULE(_ffsm_kernel, m)
{
  m.doc() = "Compiled open-loop pose-tracking run of ffsm_analysis.motion.tracking (motion and checks)";
  m.attr("EIGEN_VERSION") = std::to_string(EIGEN_WORLD_VERSION) + "." + std::to_string(EIGEN_MAJOR_VERSION)
                            + "." + std::to_string(EIGEN_MINOR_VERSION);
  m.attr("PINOCCHIO_VERSION") = PINOCCHIO_VERSION;
  py::class_<Checks>(m, "Checks")
    .def(py::init<const py::list &, const py::array_t<double> &>(), py::arg("families"),
         py::arg("q0_conj"))
    .def("__len__", &Checks::size);
  py::class_<Motion>(m, "Motion")
    .def(py::init<py::object, std::int64_t>(), py::arg("model"), py::arg("ee_frame"))
    .def("track", &Motion::track, py::arg("vel"), py::arg("dt"), py::arg("early_exit"),
         py::arg("checks"), py::arg("q_state"), py::arg("qfull"), py::arg("v"),
         py::arg("qdd"), py::arg("tau"), py::arg("euler"),
         "One run: (done, singular, violation sample, family, index, value).");
}
