//
// ffadapt compiled core: the dynamic quantities of §II (a TU with Pinocchio algorithms).
//

#include "ffadapt/dynamics.hpp"
#include "ffadapt/timing.hpp"

#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/rnea.hpp>

#include <Eigen/Cholesky>

namespace ffadapt
{
  namespace
  {
    void checkState(const Eigen::Ref<const VectorXd> & x, Eigen::Index size, const char * name)
    {
      if (x.size() != size)
        throw StateError(
          std::string(name) + ": shape (" + std::to_string(x.size()) + ",) but expected ("
          + std::to_string(size) + ",)");
      if (!x.allFinite())
        throw StateError(std::string(name) + ": non-finite entry");
    }
  } // namespace

  DynamicsQuantities::DynamicsQuantities(
    const pinocchio::Model & model,
    const std::string & base_frame,
    const Eigen::Matrix4d & base_offset)
  : model_(model)
  , data_(model)
  {
    if (!model_.existFrame(base_frame))
      throw std::invalid_argument("base frame " + base_frame + " is not a frame of the model");
    base_frame_ = model_.getFrameId(base_frame);
    if (!base_offset.allFinite())
      throw std::invalid_argument("base_offset: non-finite entry");
    const pinocchio::SE3 offset(
      base_offset.topLeftCorner<3, 3>(), base_offset.topRightCorner<3, 1>());
    offset_inv_action_ = offset.inverse().toActionMatrix();
    const int nv = model_.nv, n = nv - 6;
    H.setZero(nv, nv);
    C.setZero(nv, nv);
    J_star_e.setZero(6, n);
    L_e.setZero();
    H_star.setZero(n, n);
    c_star.setZero(n);
    J_b.setZero(6, nv);
    J_star_b.setZero(6, n);
    q_.setZero(model_.nq);
    v_.setZero(nv);
    Cv_.setZero(nv);
    J_frame_.setZero(6, nv);
    He_inv_Hem_.setZero(6, n);
  }

  void DynamicsQuantities::compute(
    const Eigen::Ref<const VectorXd> & q, const Eigen::Ref<const VectorXd> & v)
  {
    const int nv = model_.nv, n = nv - 6;
    checkState(q, model_.nq, "q");
    checkState(v, nv, "v");
    q_ = q; // plain vectors: libpinocchio_default's instantiations, the floor's
    v_ = v;
    pinocchio::crba(model_, data_, q_);
    data_.M.triangularView<Eigen::StrictlyLower>() =
      data_.M.transpose().triangularView<Eigen::StrictlyLower>();
    H = data_.M;
    C = pinocchio::computeCoriolisMatrix(model_, data_, q_, v_); // also data.J and data.oMi
    pinocchio::getFrameJacobian(model_, data_, base_frame_, pinocchio::LOCAL, J_frame_);
    const auto H_e = H.topLeftCorner<6, 6>();
    const auto H_em = H.topRightCorner(6, n);
    const Eigen::LLT<Matrix6d> llt(H_e);
    He_inv_Hem_ = llt.solve(H_em);
    const MatrixXd & He_inv_Hem = He_inv_Hem_;
    J_star_e = -He_inv_Hem;
    L_e.noalias() = H.topRows<6>() * v_;
    H_star = H.bottomRightCorner(n, n);
    H_star.noalias() -= H_em.transpose() * He_inv_Hem;
    // c* = (c_m - H_em^T H_e^-1 c_em) phidot + (c_me - H_em^T H_e^-1 c_e) xdot_e
    //    = (C v)_m - H_em^T H_e^-1 (C v)_e
    Cv_.noalias() = C * v_;
    c_star = Cv_.tail(n);
    c_star.noalias() -= H_em.transpose() * llt.solve(Vector6d(Cv_.head<6>()));
    J_b.noalias() = offset_inv_action_ * J_frame_;
    J_star_b = J_b.rightCols(n);
    J_star_b.noalias() -= J_b.leftCols<6>() * He_inv_Hem;
  }

  double DynamicsQuantities::timeFloor(
    const Eigen::Ref<const VectorXd> & q,
    const Eigen::Ref<const VectorXd> & v,
    int calls,
    int repeat)
  {
    checkState(q, model_.nq, "q");
    checkState(v, model_.nv, "v");
    pinocchio::Data data(model_);
    const VectorXd qv = q, vv = v; // as compute() calls them
    Matrix6Xd J = Matrix6Xd::Zero(6, model_.nv);
    return medianTime(
      [&]() {
        pinocchio::crba(model_, data, qv);
        pinocchio::computeCoriolisMatrix(model_, data, qv, vv);
        pinocchio::getFrameJacobian(model_, data, base_frame_, pinocchio::LOCAL, J);
      },
      calls, repeat);
  }

} // namespace ffadapt
