//
// ffadapt compiled core: the plant (the second TU with Pinocchio algorithms).
//

#include "ffadapt/plant.hpp"
#include "ffadapt/timing.hpp"

#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/centroidal.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/math/taylor-expansion.hpp>

#include <cmath>

namespace ffadapt
{
  namespace
  {
    /// x y z qx qy qz qw of a placement (pin.SE3ToXYZQUAT).
    Vector7d toXYZQuat(const pinocchio::SE3 & M)
    {
      Vector7d out;
      const Eigen::Quaterniond quat(M.rotation());
      out << M.translation(), quat.coeffs(); // coeffs: x y z w
      return out;
    }
  } // namespace

  Vector6d
  worldAligned(const Eigen::Ref<const Vector7d> & pose, const Eigen::Ref<const Vector6d> & twist)
  {
    Eigen::Quaterniond quat(pose[6], pose[3], pose[4], pose[5]);
    quat.normalize();
    const Matrix3d R = quat.toRotationMatrix();
    Vector6d out;
    out << R * twist.head<3>(), R * twist.tail<3>();
    return out;
  }

  Plant::Plant(
    const pinocchio::Model & model,
    const std::string & base_frame,
    const Eigen::Matrix4d & base_offset)
  : model_(model)
  , data_(model)
  , kin_data_(model)
  {
    if (!model_.existFrame(base_frame))
      throw std::invalid_argument("base frame " + base_frame + " is not a frame of the model");
    base_frame_ = model_.getFrameId(base_frame);
    if (!base_offset.allFinite())
      throw std::invalid_argument("base_offset: non-finite entry");
    base_offset_ =
      pinocchio::SE3(base_offset.topLeftCorner<3, 3>(), base_offset.topRightCorner<3, 1>());
    tau_full_.setZero(model_.nv);
    q_.setZero(model_.nq);
    v_.setZero(model_.nv);
    H_.setZero(model_.nv, model_.nv);
  }

  void Plant::aba(
    const Eigen::Ref<const VectorXd> & q,
    const Eigen::Ref<const VectorXd> & v,
    const Eigen::Ref<const VectorXd> & tau_inv,
    Eigen::Ref<VectorXd> vdot)
  {
    // plain vectors: the call is then libpinocchio_default's instantiation, the one the
    // floor times
    q_ = q;
    v_ = v;
    tau_full_.tail(model_.nv - 6) = tau_inv;
    vdot = pinocchio::aba(model_, data_, q_, v_, tau_full_);
  }

  void Plant::integrate(
    const Eigen::Ref<const VectorXd> & q,
    const Eigen::Ref<const VectorXd> & theta,
    Eigen::Ref<VectorXd> q_out) const
  {
    // pinocchio::integrate's arithmetic without its joint visitor: the free flyer on SE(3),
    // then the joints, all of one coordinate per degree of freedom (nq = nv + 1, checked
    // when the model was built), on their vector spaces
    typedef pinocchio::SpecialEuclideanOperationTpl<3, double, 0> SE3Group;
    SE3Group().integrate(q.head<7>(), theta.head<6>(), q_out.head<7>());
    q_out.tail(model_.nv - 6) = q.tail(model_.nv - 6) + theta.tail(model_.nv - 6);
  }

  Vector6d Plant::pullback(const Vector6d & theta_root, const Vector6d & v_root) const
  {
    // Jlog6(exp6(θ)) v without forming exp6(θ) and taking its logarithm: for |ω| < π,
    // log3(exp3(ω)) = ω, so Pinocchio's Jlog6 (src/spatial/log.hxx) is evaluated at t = |ω|
    // and at exp6's translation p = V(ω) ρ (src/spatial/explog.hxx), with their formulas and
    // Taylor branches; one sincos instead of three and an arccosine
    const Vector3d rho = theta_root.head<3>(), w = theta_root.tail<3>();
    const double t2 = w.squaredNorm(), t = std::sqrt(t2);
    if (!(t < 1.0)) // never within an RK4 step (|ω| dt); the general path
    {
      Matrix6d J;
      pinocchio::Jlog6(pinocchio::exp6(pinocchio::Motion(theta_root)), J);
      return J * v_root;
    }
    const double prec = pinocchio::TaylorSeriesExpansion<double>::precision<3>();
    const bool small = t < prec;
    const double st = std::sin(t), ct = std::cos(t);
    // exp6's translation
    const double alpha_v = small ? 1.0 - t2 / 6 : st / t;
    const double alpha_w = small ? 1.0 / 6.0 - t2 / 120 : (1.0 - alpha_v) / t2;
    const double alpha_wxv = small ? 0.5 - t2 / 24 : (1.0 - ct) / t2;
    const Vector3d p = alpha_v * rho + (alpha_w * w.dot(rho)) * w + alpha_wxv * w.cross(rho);
    // Jlog3(t, ω) = A, the diagonal blocks
    double alpha, diag, beta, beta_dot_over_theta;
    if (small)
    {
      alpha = 1.0 / 12.0 + t2 / 720;
      diag = 0.5 * (2.0 - t2 / 6);
      beta = 1.0 / 12.0 + t2 / 720;
      beta_dot_over_theta = 1.0 / 360.0;
    }
    else
    {
      const double st_1mct = st / (1.0 - ct), tinv = 1.0 / t, t2inv = tinv * tinv;
      const double inv_2_2ct = 1.0 / (2.0 * (1.0 - ct));
      alpha = 1.0 / t2 - st_1mct / (2.0 * t);
      diag = 0.5 * (t * st_1mct);
      beta = t2inv - st * tinv * inv_2_2ct;
      beta_dot_over_theta = -2.0 * t2inv * t2inv + (1.0 + st * tinv) * t2inv * inv_2_2ct;
    }
    Matrix3d A = alpha * w * w.transpose();
    A.diagonal().array() += diag;
    A += 0.5 * pinocchio::skew(w);
    // the upper right block B = C A
    const double wTp = w.dot(p);
    const Vector3d v3 =
      (beta_dot_over_theta * wTp) * w - (t2 * beta_dot_over_theta + 2.0 * beta) * p;
    Matrix3d C = v3 * w.transpose();
    C.noalias() += beta * w * p.transpose();
    C.diagonal().array() += wTp * beta;
    C += 0.5 * pinocchio::skew(p);
    const Vector3d A_va = A * v_root.tail<3>();
    Vector6d out;
    out.head<3>() = A * v_root.head<3>() + C * A_va; // B v_a = C (A v_a)
    out.tail<3>() = A_va;
    return out;
  }

  void Plant::toBase(
    const Eigen::Ref<const VectorXd> & q,
    const Eigen::Ref<const VectorXd> & v,
    Eigen::Ref<VectorXd> q_base,
    Eigen::Ref<VectorXd> v_base)
  {
    const int n = model_.nv - 6;
    pinocchio::forwardKinematics(model_, kin_data_, q, v);
    const pinocchio::SE3 M_base =
      pinocchio::updateFramePlacement(model_, kin_data_, base_frame_) * base_offset_;
    q_base.head<7>() = toXYZQuat(M_base);
    q_base.tail(n) = -q.tail(n).reverse();
    const pinocchio::Motion v_frame =
      pinocchio::getFrameVelocity(model_, kin_data_, base_frame_, pinocchio::LOCAL);
    v_base.head<6>() = base_offset_.actInv(v_frame).toVector();
    v_base.tail(n) = -v.tail(n).reverse();
  }

  void Plant::setBaseChain(const pinocchio::Model & base_model, const std::string & ee_frame)
  {
    if (base_model.nq != model_.nq || base_model.nv != model_.nv)
      throw std::invalid_argument(
        "the base-rooted chain has nv = " + std::to_string(base_model.nv) + ", the plant "
        + std::to_string(model_.nv));
    if (!base_model.existFrame(ee_frame))
      throw std::invalid_argument(
        "end-effector frame " + ee_frame + " is not a frame of the base-rooted chain");
    base_model_ = base_model;
    base_data_ = pinocchio::Data(base_model_);
    ee_frame_ = base_model_.getFrameId(ee_frame);
    has_base_chain_ = true;
  }

  void Plant::endEffectorTwist(
    const Eigen::Ref<const VectorXd> & q_base,
    const Eigen::Ref<const VectorXd> & v_base,
    Eigen::Ref<VectorXd> v_ee)
  {
    if (!has_base_chain_)
      throw std::logic_error("the plant has no base-rooted chain");
    pinocchio::forwardKinematics(base_model_, base_data_, q_base, v_base);
    v_ee =
      pinocchio::getFrameVelocity(base_model_, base_data_, ee_frame_, pinocchio::LOCAL).toVector();
  }

  const MatrixXd & Plant::inertia(const Eigen::Ref<const VectorXd> & q)
  {
    pinocchio::crba(model_, data_, q);
    data_.M.triangularView<Eigen::StrictlyLower>() =
      data_.M.transpose().triangularView<Eigen::StrictlyLower>();
    H_ = data_.M;
    return H_;
  }

  Vector6d
  Plant::worldMomentum(const Eigen::Ref<const VectorXd> & q, const Eigen::Ref<const VectorXd> & v)
  {
    pinocchio::computeCentroidalMomentum(model_, data_, q, v); // also the centre of mass
    const pinocchio::Force & h = data_.hg; // about the centre of mass, world-aligned
    const Vector3d c = data_.com[0];
    Vector6d out;
    out << h.linear(), h.angular() + c.cross(h.linear());
    return out;
  }

  double Plant::timeAba(
    const Eigen::Ref<const VectorXd> & q,
    const Eigen::Ref<const VectorXd> & v,
    const Eigen::Ref<const VectorXd> & tau_inv,
    int calls,
    int repeat)
  {
    checkSize(q.size(), model_.nq, "q");
    checkSize(v.size(), model_.nv, "v");
    checkSize(tau_inv.size(), model_.nv - 6, "tau");
    pinocchio::Data data(model_);
    const VectorXd qv = q, vv = v; // as aba() calls it
    VectorXd tau = VectorXd::Zero(model_.nv);
    tau.tail(model_.nv - 6) = tau_inv;
    return medianTime([&]() { pinocchio::aba(model_, data, qv, vv, tau); }, calls, repeat);
  }

} // namespace ffadapt
