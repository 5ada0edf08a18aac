// ffsm_kernel: the per-sample MOTION of an open-loop pose-tracking run (issue #13), compiled.
//
// One translation unit.  For samples i0 .. i1-1 of a TrajectoryTracker run (tracking mode 1,
// feedback gain 0, zero momentum) it does exactly what the Python loop of
// ffsm_analysis/tracking.py does per sample:
//   M = crba(q) (symmetrized), J = the frame Jacobian (LOCAL_WORLD_ALIGNED) of the EE frame,
//   J_bm = -H_b^-1 H_bm (Cholesky of H_b), J* = J [J_bm; I],
//   qdot = J*^T (J* J*^T)^-1 xdot_d (Cholesky of the 6x6 normal matrix),
//   v = [J_bm qdot; qdot], h = nonLinearEffects(q, v), q <- integrate(q, v dt)
// and writes q, v, M, h into the caller's per-sample arrays.  The constraint checks stay in
// Python.  The pinocchio::Model is the live pin.Model of the Python side (payload fused by
// FreeFloatingManipulator.set_payload), reached through boost.python's converter registry, so
// nothing of the model is copied and the call sequence runs against the same libpinocchio the
// pin wheel ships (its explicit template instantiations: no algorithm is compiled here).
#include <cmath>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>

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

// The workspace of one manipulator: the model (borrowed, kept alive) and its own Data.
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

  // Samples [i0, i1): returns -1, or the first sample whose H_b or J* J*^T is not positive
  // definite (nothing of that sample is written but q).  q_state: in, q_i0; out, q_i1 (or the
  // last q written when i1 is the last sample).
  std::int64_t run(const py::array & vel_a, double dt, std::int64_t i0, std::int64_t i1,
                   const py::array & q_a, const py::array & qfull_a, const py::array & v_a,
                   const py::array & m_a, const py::array & h_a)
  {
    const Arr vel = checked(vel_a, 2, "vel"), q_state = checked(q_a, 1, "q_state");
    const Arr qfull = checked(qfull_a, 2, "qfull"), v_out = checked(v_a, 2, "v");
    const Arr m_out = checked(m_a, 3, "m"), h_out = checked(h_a, 2, "h");
    const Model & model = *model_;
    if (model.nv != nv_ || model.nq != nq_)
      throw py::value_error("ffsm_kernel: the model changed shape");
    const std::int64_t k_tot = vel.shape[0];
    const std::int64_t n = nv_ - 6;
    if (vel.shape[1] != 6 || q_state.shape[0] != nq_ || qfull.shape[0] < i1
        || qfull.shape[1] != nq_ || v_out.shape[0] < i1 || v_out.shape[1] != nv_
        || m_out.shape[0] < i1 || m_out.shape[1] != nv_ || m_out.shape[2] != nv_
        || h_out.shape[0] < i1 || h_out.shape[1] != nv_ || i0 < 0 || i1 > k_tot || i0 > i1)
      throw py::value_error("ffsm_kernel: array shapes or sample range do not match the model");

    Eigen::VectorXd q = Eigen::Map<const Eigen::VectorXd>(q_state.ptr, nq_);
    Eigen::VectorXd v(nv_), step(nv_), q_next(nq_);
    pinocchio::Data::Matrix6x jac(6, nv_);
    Eigen::Matrix<double, 6, Dynamic> j_bm(6, n), j_star(6, n);
    Eigen::Matrix<double, 6, 6> a_at;
    Eigen::Matrix<double, 6, 1> y;
    Eigen::VectorXd qd(n);
    Eigen::LLT<Eigen::Matrix<double, 6, 6>> llt_b, llt_a;
    std::int64_t singular = -1;
    {
      py::gil_scoped_release unlocked;
      for (std::int64_t i = i0; i < i1; ++i)
      {
        Eigen::Map<Eigen::VectorXd>(qfull.ptr + i * nq_, nq_) = q;
        jac.setZero();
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
        j_bm = -llt_b.solve(M.topRightCorner(6, n));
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
        Eigen::Map<MatR>(m_out.ptr + i * nv_ * nv_, nv_, nv_) = M;
        pinocchio::nonLinearEffects(model, data_, Eigen::Ref<const Eigen::VectorXd>(q),
                                    Eigen::Ref<const Eigen::VectorXd>(v));
        Eigen::Map<Eigen::VectorXd>(h_out.ptr + i * nv_, nv_) = data_.nle;
        if (i + 1 < k_tot)
        {
          step = v * dt;
          pinocchio::integrate(model, q, step, q_next);
          q.swap(q_next);
        }
      }
    }
    Eigen::Map<Eigen::VectorXd>(q_state.ptr, nq_) = q;
    return singular;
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
  m.doc() = "Compiled motion kernel of ffsm_analysis.tracking (open-loop pose tracking)";
  m.attr("EIGEN_VERSION") = std::to_string(EIGEN_WORLD_VERSION) + "." + std::to_string(EIGEN_MAJOR_VERSION)
                            + "." + std::to_string(EIGEN_MINOR_VERSION);
  m.attr("PINOCCHIO_VERSION") = PINOCCHIO_VERSION;
  py::class_<Motion>(m, "Motion")
    .def(py::init<py::object, std::int64_t>(), py::arg("model"), py::arg("ee_frame"))
    .def("run", &Motion::run, py::arg("vel"), py::arg("dt"), py::arg("i0"), py::arg("i1"),
         py::arg("q_state"), py::arg("qfull"), py::arg("v"), py::arg("m"), py::arg("h"),
         "Motion of samples [i0, i1); returns -1 or the first singular sample.");
}
