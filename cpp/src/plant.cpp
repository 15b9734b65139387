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
    Matrix6d J;
    pinocchio::Jlog6(pinocchio::exp6(pinocchio::Motion(theta_root)), J);
    return J * v_root;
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
