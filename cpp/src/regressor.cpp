//
// ffadapt compiled core: the exact regressor (one of the two TUs with Pinocchio algorithms).
//

#include "ffadapt/regressor.hpp"
#include "ffadapt/timing.hpp"

#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/regressor.hpp>
#include <pinocchio/algorithm/rnea.hpp>

namespace ffadapt
{
  namespace
  {
    /// L(x) (3 x 6): L(x) (Ixx, Ixy, Iyy, Ixz, Iyz, Izz) = I_o x (Pinocchio's bigL).
    inline void addL(const Vector3d & x, Eigen::Block<Matrix6x10d, 3, 6> out)
    {
      out(0, 0) += x[0];
      out(0, 1) += x[1];
      out(0, 3) += x[2];
      out(1, 1) += x[0];
      out(1, 2) += x[1];
      out(1, 4) += x[2];
      out(2, 3) += x[0];
      out(2, 4) += x[1];
      out(2, 5) += x[2];
    }

    /// [x]x written into a 3 x 3 block, times sign.
    template<typename Block>
    inline void setSkew(const Vector3d & x, double sign, Block out)
    {
      out << 0.0, -sign * x[2], sign * x[1], sign * x[2], 0.0, -sign * x[0], -sign * x[1],
        sign * x[0], 0.0;
    }

    /// The regressor of the bilinear body term 1/2 (v x* I w + w x* I v), without its
    /// acceleration-like part 1/2 I (v x w): Pinocchio's bodyRegressor(u, 0) is quadratic in
    /// u, and this is its polarisation 1/4 [B(v + w, 0) - B(v - w, 0)], written out (the
    /// products p_ij = 1/2 (ω_v,i ω_w,j + ω_w,i ω_v,j) in place of ω_i ω_j).
    void bilinearRegressor(const Vector6d & v, const Vector6d & w, Matrix6x10d & out)
    {
      const Vector3d vl = v.head<3>(), va = v.tail<3>(), wl = w.head<3>(), wa = w.tail<3>();
      const Matrix3d pm = 0.5 * (va * wa.transpose() + wa * va.transpose());
      const Vector3d q0 = 0.5 * (va.cross(wl) + wa.cross(vl));
      out.setZero();
      out.block<3, 1>(0, 0) = q0;
      out.block<3, 3>(0, 1) = pm;
      out.block<3, 3>(0, 1).diagonal().array() -= pm.trace(); // [ω]x² = ω ω^T - |ω|² I
      setSkew(q0, -1.0, out.block<3, 3>(3, 1));
      // [ω]x L(ω) (Pinocchio's crossBigL), polarised
      const double p00 = pm(0, 0), p11 = pm(1, 1), p22 = pm(2, 2);
      const double p10 = pm(1, 0), p20 = pm(2, 0), p21 = pm(2, 1);
      out.block<3, 6>(3, 4) << 0.0, -p20, -p21, p10, p11 - p22, p21, p20, p21, 0.0, p22 - p00, -p10,
        -p20, -p10, p00 - p11, p10, -p21, p20, 0.0;
    }

    /// out += the regressor of I x (Pinocchio's bodyRegressor(0, x)).
    void addAccelerationRegressor(const Vector6d & x, Matrix6x10d & out)
    {
      const Vector3d xl = x.head<3>(), xa = x.tail<3>();
      out.block<3, 1>(0, 0) += xl;
      Matrix3d X;
      setSkew(xa, 1.0, X.block<3, 3>(0, 0));
      out.block<3, 3>(0, 1) += X;
      setSkew(xl, -1.0, X.block<3, 3>(0, 0));
      out.block<3, 3>(3, 1) += X;
      addL(xa, out.block<3, 6>(3, 4));
    }
  } // namespace

  Matrix6d spatialInertiaMatrix(const Vector10d & pi)
  {
    Matrix6d out = Matrix6d::Zero();
    const Vector3d h = pi.segment<3>(1);
    out.topLeftCorner<3, 3>().diagonal().setConstant(pi[0]);
    out.topRightCorner<3, 3>() = -pinocchio::skew(h);
    out.bottomLeftCorner<3, 3>() = pinocchio::skew(h);
    Matrix3d I_o;
    I_o << pi[4], pi[5], pi[7], pi[5], pi[6], pi[8], pi[7], pi[8], pi[9];
    out.bottomRightCorner<3, 3>() = I_o;
    return out;
  }

  Regressor::Regressor(
    const pinocchio::Model & known_model, const std::vector<UncertainBody> & bodies)
  : model_(known_model)
  , data_(known_model)
  , bodies_(bodies)
  , nv_(known_model.nv)
  {
    if (bodies_.empty())
      throw std::invalid_argument("bodies: at least one uncertain body is needed");
    for (const UncertainBody & b : bodies_)
      if (b.joint_id < 1 || b.joint_id >= model_.njoints)
        throw std::invalid_argument(
          "bodies: joint id " + std::to_string(b.joint_id) + " is not a joint of the model (1.."
          + std::to_string(model_.njoints - 1) + ")");
    const size_t nb = bodies_.size();
    I_.assign(nb, Matrix6d::Zero());
    IJm_.setZero(6, nv_ - 6);
    J_.assign(nb, Matrix6Xd::Zero(6, nv_));
    dJ_.assign(nb, Matrix6Xd::Zero(6, nv_));
    for (size_t k = 0; k < nb; ++k)
      if (bodies_[k].joint_id == 1) // the root free flyer: J = [I 0], Jdot = 0 at every state
        J_[k].leftCols<6>().setIdentity();
    v_k_.assign(nb, Vector6d::Zero());
    w_k_.assign(nb, Vector6d::Zero());
    alpha_k_.assign(nb, Vector6d::Zero());
    Phi_.assign(nb, Matrix6x10d::Zero());
    Phi_quad_.assign(nb, Matrix6x10d::Zero());
    half_vxw_.assign(nb, Vector6d::Zero());
    v_r_.setZero(nv_);
    a_r_.setZero(nv_);
    q_.setZero(model_.nq);
    v_.setZero(nv_);
    IJ_.setZero(6, nv_);
  }

  void Regressor::update(const Eigen::Ref<const VectorXd> & q, const Eigen::Ref<const VectorXd> & v)
  {
    checkSize(q.size(), model_.nq, "q");
    checkSize(v.size(), nv_, "v");
    q_ = q; // plain vectors: libpinocchio_default's instantiations, the floor's
    v_ = v;
    pinocchio::crba(model_, data_, q_);
    // crba fills the upper triangle only (Python's pin.crba symmetrises); H_known() is
    // data_.M
    data_.M.triangularView<Eigen::StrictlyLower>() =
      data_.M.transpose().triangularView<Eigen::StrictlyLower>();
    pinocchio::computeCoriolisMatrix(model_, data_, q_, v_); // C_known() is data_.C
    for (size_t k = 0; k < bodies_.size(); ++k)
    {
      const int jid = bodies_[k].joint_id;
      if (jid == 1) // the root: J = [I 0], Jdot = 0
      {
        v_k_[k] = v_.head<6>();
        continue;
      }
      pinocchio::getJointJacobian(
        model_, data_, (pinocchio::JointIndex)jid, pinocchio::LOCAL, J_[k]);
      pinocchio::getJointJacobianTimeVariation(
        model_, data_, (pinocchio::JointIndex)jid, pinocchio::LOCAL, dJ_[k]);
      v_k_[k].noalias() = J_[k].lazyProduct(v_); // 6 x nv: no GEMV dispatch
    }
  }

  void Regressor::setReferenceVelocity(const Eigen::Ref<const VectorXd> & v_r)
  {
    checkSize(v_r.size(), nv_, "v_r");
    v_r_ = v_r;
    for (size_t k = 0; k < bodies_.size(); ++k)
    {
      if (bodies_[k].joint_id == 1)
        w_k_[k] = v_r_.head<6>();
      else
        w_k_[k].noalias() = J_[k].lazyProduct(v_r_);
      // 1/2 (v x* I w + w x* I v), bilinear in (v, w)
      bilinearRegressor(v_k_[k], w_k_[k], Phi_quad_[k]);
      const pinocchio::Motion v(v_k_[k]), w(w_k_[k]);
      half_vxw_[k] = 0.5 * v.cross(w).toVector();
    }
  }

  void Regressor::setReferenceAcceleration(const Eigen::Ref<const VectorXd> & a_r)
  {
    checkSize(a_r.size(), nv_, "a_r");
    a_r_ = a_r;
    for (size_t k = 0; k < bodies_.size(); ++k)
    {
      if (bodies_[k].joint_id == 1)
        alpha_k_[k] = a_r_.head<6>();
      else
      {
        alpha_k_[k].noalias() = J_[k].lazyProduct(a_r_);
        alpha_k_[k].noalias() += dJ_[k].lazyProduct(v_r_);
      }
      // I (alpha + 1/2 v x w) + 1/2 (v x* I w + w x* I v)
      Phi_[k] = Phi_quad_[k];
      addAccelerationRegressor(alpha_k_[k] + half_vxw_[k], Phi_[k]);
    }
  }

  void Regressor::effort(const Eigen::Ref<const VectorXd> & a, Eigen::Ref<VectorXd> out) const
  {
    checkSize(a.size(), nParams(), "a");
    out.noalias() = data_.M.lazyProduct(a_r_);
    out.noalias() += data_.C.lazyProduct(v_r_);
    for (size_t k = 0; k < bodies_.size(); ++k)
    {
      // Phi_k M_k a_k, never forming Phi_k M_k
      const Vector10d pi =
        bodies_[k].M.lazyProduct(a.segment<10>(10 * Eigen::Index(k))); // 10 x 10: no GEMV
      const Vector6d f = Phi_[k] * pi;
      if (bodies_[k].joint_id == 1)
        out.head<6>() += f;
      else
        out.noalias() += J_[k].transpose().lazyProduct(f);
    }
  }

  void Regressor::regressorTranspose(
    const Eigen::Ref<const VectorXd> & u, Eigen::Ref<VectorXd> out) const
  {
    checkSize(u.size(), nv_, "u");
    for (size_t k = 0; k < bodies_.size(); ++k)
    {
      const Vector6d Ju =
        bodies_[k].joint_id == 1 ? Vector6d(u.head<6>()) : Vector6d(J_[k].lazyProduct(u));
      const Vector10d PhiT_Ju = Phi_[k].transpose() * Ju;
      out.segment<10>(10 * Eigen::Index(k)).noalias() =
        bodies_[k].M.transpose().lazyProduct(PhiT_Ju);
    }
  }

  void Regressor::inertia(const Eigen::Ref<const VectorXd> & a, Eigen::Ref<MatrixXd> out)
  {
    checkSize(a.size(), nParams(), "a");
    out = data_.M;
    bool mirrored = false;
    for (size_t k = 0; k < bodies_.size(); ++k)
    {
      const Vector10d pi =
        bodies_[k].M.lazyProduct(a.segment<10>(10 * Eigen::Index(k))); // 10 x 10: no GEMV
      const Matrix6d & I = I_[k] = spatialInertiaMatrix(pi);
      if (bodies_[k].joint_id == 1)
        out.topLeftCorner<6, 6>() += I; // J = [I 0]
      else
      {
        // J^T I J is symmetric: its lower triangle as 6-vector dot products, then mirrored
        IJ_.noalias() = I.lazyProduct(J_[k]);
        const Matrix6Xd & J = J_[k];
        for (int c = 0; c < nv_; ++c)
          for (int r = c; r < nv_; ++r)
            out(r, c) += J.col(r).dot(IJ_.col(c));
        mirrored = true;
      }
    }
    if (mirrored)
      out.triangularView<Eigen::StrictlyUpper>() = out.transpose();
  }

  void Regressor::couplingInertia(const Eigen::Ref<const VectorXd> & a, Eigen::Ref<MatrixXd> H_em)
  {
    checkSize(a.size(), nParams(), "a");
    const int n = nv_ - 6;
    H_em = data_.M.topRightCorner(6, n);
    for (size_t k = 0; k < bodies_.size(); ++k)
    {
      const Vector10d pi =
        bodies_[k].M.lazyProduct(a.segment<10>(10 * Eigen::Index(k))); // 10 x 10: no GEMV
      I_[k] = spatialInertiaMatrix(pi);
      if (bodies_[k].joint_id == 1)
        continue; // J = [I 0]: J^T I J has no coupling block
      // the coupling block of J^T I J: J_e^T (I J_m)
      IJm_.noalias() = I_[k].lazyProduct(J_[k].rightCols(n));
      H_em.noalias() += J_[k].leftCols<6>().transpose().lazyProduct(IJm_);
    }
  }

  void Regressor::inertiaTimes(const Eigen::Ref<const VectorXd> & x, Eigen::Ref<VectorXd> out) const
  {
    checkSize(x.size(), nv_, "x");
    out.noalias() = data_.M.lazyProduct(x);
    for (size_t k = 0; k < bodies_.size(); ++k)
    {
      if (bodies_[k].joint_id == 1)
        out.head<6>() += I_[k] * x.head<6>();
      else
      {
        const Vector6d Jx = J_[k].lazyProduct(x);
        const Vector6d f = I_[k] * Jx;
        out.noalias() += J_[k].transpose().lazyProduct(f);
      }
    }
  }

  void Regressor::regressor(
    const Eigen::Ref<const VectorXd> & v_r,
    const Eigen::Ref<const VectorXd> & a_r,
    Eigen::Ref<VectorXd> W,
    Eigen::Ref<MatrixXd> Yfull)
  {
    setReferenceVelocity(v_r);
    setReferenceAcceleration(a_r);
    W.noalias() = data_.M * a_r_;
    W.noalias() += data_.C * v_r_;
    for (size_t k = 0; k < bodies_.size(); ++k)
      Yfull.middleCols<10>(10 * Eigen::Index(k)).noalias() =
        J_[k].transpose() * (Phi_[k] * bodies_[k].M);
  }

  double Regressor::timeFloor(
    const Eigen::Ref<const VectorXd> & q,
    const Eigen::Ref<const VectorXd> & v,
    int calls,
    int repeat)
  {
    checkSize(q.size(), model_.nq, "q");
    checkSize(v.size(), nv_, "v");
    pinocchio::Data data(model_);
    const VectorXd qv = q, vv = v; // as update() calls them
    Matrix6Xd J = Matrix6Xd::Zero(6, nv_), dJ = Matrix6Xd::Zero(6, nv_);
    return medianTime(
      [&]() {
        pinocchio::crba(model_, data, qv);
        pinocchio::computeCoriolisMatrix(model_, data, qv, vv);
        for (const UncertainBody & b : bodies_)
          if (b.joint_id != 1)
          {
            pinocchio::getJointJacobian(
              model_, data, (pinocchio::JointIndex)b.joint_id, pinocchio::LOCAL, J);
            pinocchio::getJointJacobianTimeVariation(
              model_, data, (pinocchio::JointIndex)b.joint_id, pinocchio::LOCAL, dJ);
          }
      },
      calls, repeat);
  }

} // namespace ffadapt
