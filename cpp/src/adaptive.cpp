//
// ffadapt compiled core: the adaptive controller, eqs. (9)-(14) (Eigen only; the Pinocchio
// work is the regressor's).
//

#include "ffadapt/adaptive.hpp"
#include "ffadapt/timing.hpp"

#include <Eigen/Geometry>
#include <Eigen/LU>

#include <cmath>

namespace ffadapt
{
  namespace
  {
    /// ``a x b`` for 3-vectors.
    inline Vector3d cross(const Vector3d & a, const Vector3d & b)
    {
      return a.cross(b);
    }

    /// ffadapt.validation.check_unit_quaternion: |q| = 1 within 1e-6, else StateError "name:
    /// quaternion has norm ..., expected 1 (tolerance 1e-06)".
    void checkQuaternion(double x, double y, double z, double w, const char * name)
    {
      const double nq = std::sqrt(x * x + y * y + z * z + w * w);
      if (std::abs(nq - 1.0) > 1e-6)
        throw StateError(
          std::string(name) + ": quaternion has norm " + formatG(nq, 8)
          + ", expected 1 (tolerance 1e-06)");
    }

    /// Every off-diagonal entry exactly zero.
    bool exactlyDiagonal(const MatrixXd & M)
    {
      for (Eigen::Index j = 0; j < M.cols(); ++j)
        for (Eigen::Index i = 0; i < M.rows(); ++i)
          if (i != j && M(i, j) != 0.0)
            return false;
      return true;
    }

    /// The measurement and state checks of the Python reference (ffadapt.validation
    /// check_vector): StateError "name: problem".
    void checkFinite(const Eigen::Ref<const VectorXd> & x, const char * name)
    {
      if (!x.allFinite())
        throw StateError(std::string(name) + ": non-finite entry");
    }

    void checkStateSize(Eigen::Index size, Eigen::Index expected, const char * name)
    {
      if (size != expected)
        throw StateError(
          std::string(name) + ": shape (" + std::to_string(size) + ",) but expected ("
          + std::to_string(expected) + ",)");
    }

    /// The orientation error of §III-A and its exact time derivative
    /// (ffadapt/dynamics/orientation.py):
    /// e_o = xi eps_d - xi_d eps - eps_d x eps, world-frame angular velocities, quaternions
    /// (x, y, z, w) with xi = w the scalar part.
    void errorAndRate(
      const Eigen::Vector4d & quat,
      const Eigen::Vector4d & quat_d,
      const Vector3d & omega,
      const Vector3d & omega_d,
      Vector3d & e_o,
      Vector3d & de_o)
    {
      const Vector3d eps = quat.head<3>(), eps_d = quat_d.head<3>();
      const double xi = quat[3], xi_d = quat_d[3];
      e_o = xi * eps_d - xi_d * eps - cross(eps_d, eps);
      // quaternion rates: epsdot = 1/2 (xi omega + omega x eps), xidot = -1/2 omega . eps
      const Vector3d deps = 0.5 * (xi * omega + cross(omega, eps));
      const double dxi = -0.5 * omega.dot(eps);
      const Vector3d deps_d = 0.5 * (xi_d * omega_d + cross(omega_d, eps_d));
      const double dxi_d = -0.5 * omega_d.dot(eps_d);
      de_o = dxi * eps_d + xi * deps_d - dxi_d * eps - xi_d * deps - cross(deps_d, eps)
             - cross(eps_d, deps);
    }
  } // namespace

  AdaptiveController::AdaptiveController(
    const Regressor & regressor, const ControllerSettings & settings)
  : regressor_(regressor)
  , settings_(settings)
  , n_(regressor.nv() - 6)
  , p_(regressor.nParams())
  , nv_(regressor.nv())
  , dls_(regressor.nv() - 6, settings.dls_damping)
  , svd_(6, regressor.nv() - 6, Eigen::ComputeThinU | Eigen::ComputeThinV)
  {
    // sizes only: the values are the Python controller's, checked there
    const ControllerSettings & s = settings_;
    checkShape(s.K_v.rows(), s.K_v.cols(), 6, 6, "K_v");
    checkShape(s.Lambda.rows(), s.Lambda.cols(), 6, 6, "Lambda");
    if (
      s.Lambda_q.rows() != n_ || s.Lambda_q.cols() != n_ || s.Gamma_inv.rows() != p_
      || s.Gamma_inv.cols() != p_)
      throw std::invalid_argument(
        "gains: gains are for n=" + std::to_string(s.Lambda_q.rows())
        + ", p=" + std::to_string(s.Gamma_inv.rows()) + "; robot has n=" + std::to_string(n_)
        + ", p=" + std::to_string(p_));
    checkSize(s.a_hat0.size(), p_, "a_hat0");
    checkSize(s.centering_mid.size(), n_, "centering_mid");
    checkSize(s.centering_weight.size(), n_, "centering_weight");
    K_v_ = s.K_v;
    Lambda_ = s.Lambda;

    // Λ_q is given in URDF joint order; (12) is written on the inverted chain, whose joints
    // are reversed with opposite sign, so the gain there is Λ_q reversed in both indices
    Lambda_q_inv_ = s.Lambda_q.reverse();
    Lambda_q_diagonal_ = exactlyDiagonal(Lambda_q_inv_);
    Lambda_q_inv_diag_ = Lambda_q_inv_.diagonal();
    Gamma_inv_diagonal_ = exactlyDiagonal(s.Gamma_inv);
    Gamma_inv_diag_ = s.Gamma_inv.diagonal();

    H_hat_.setZero(nv_, nv_);
    phidot_r_.setZero(n_);
    v_r_.setZero(nv_);
    a_r_.setZero(nv_);
    v_printed_.setZero(nv_);
    b_.setZero(nv_);
    rhs_full_.setZero(nv_);
    phiddot_r_.setZero(n_);
    s_q_.setZero(n_);
    u_.setZero(nv_);
    y_.setZero(n_);
    phidot_c_.setZero(n_);
    a_hat_dot_.setZero(p_);
    regressor_u_.setZero(p_);
    tau_inv_.setZero(n_);
    H_em_.setZero(6, n_);
    x_.setZero(nv_);
    Hx_.setZero(nv_);
    dls_rhs_.setZero();
    dls_y_.setZero(n_, 2);
  }

  void AdaptiveController::checkMeasurement(
    const Eigen::Ref<const VectorXd> & q, const Eigen::Ref<const VectorXd> & v) const
  {
    checkStateSize(q.size(), 7 + n_, "measurement.q");
    checkFinite(q, "measurement.q");
    checkStateSize(v.size(), 6 + n_, "measurement.v");
    checkFinite(v, "measurement.v");
    checkQuaternion(q[3], q[4], q[5], q[6], "measurement.q[3:7]");
  }

  void AdaptiveController::outputReference(
    const Eigen::Ref<const VectorXd> & q,
    const Eigen::Ref<const VectorXd> & v,
    const Reference & ref)
  {
    checkFinite(ref.pose, "reference.pose");
    checkQuaternion(ref.pose[3], ref.pose[4], ref.pose[5], ref.pose[6], "reference.pose[3:7]");
    checkFinite(ref.twist, "reference.twist");
    checkFinite(ref.accel, "reference.accel");
    const Eigen::Quaterniond quat(q[6], q[3], q[4], q[5]);
    const Matrix3d R = quat.toRotationMatrix();
    const Vector3d v_L = v.head<3>(), omega_L = v.segment<3>(3);
    // xdot_w: world-frame linear velocity of the end-effector origin and angular velocity
    Vector6d xdot_w;
    xdot_w << R * v_L, R * omega_L;
    Vector3d e_o, de_o;
    errorAndRate(
      q.segment<4>(3), ref.pose.tail<4>(), xdot_w.tail<3>(), ref.twist.tail<3>(), e_o, de_o);
    Vector6d x_tilde, xdot_tilde;
    x_tilde << ref.pose.head<3>() - q.head<3>(), e_o;
    xdot_tilde << ref.twist.head<3>() - xdot_w.head<3>(), de_o;
    // (9): eta_w = twist_d + K_v x_tilde, its exact derivative; (10): s_w = eta_w - xdot_w
    const Vector6d eta_w = ref.twist + K_v_ * x_tilde;
    const Vector6d etadot_w = ref.accel + K_v_ * xdot_tilde;
    const Vector6d Lambda_s_w = Lambda_ * (eta_w - xdot_w);
    // LOCAL: R^T on each 3-block; etadot_L gets - omega_L x eta_L on each block
    for (int i = 0; i < 6; i += 3)
    {
      eta_.segment<3>(i).noalias() = R.transpose() * eta_w.segment<3>(i);
      etadot_.segment<3>(i).noalias() = R.transpose() * etadot_w.segment<3>(i);
      etadot_.segment<3>(i) -= cross(omega_L, eta_.segment<3>(i));
      Lambda_s_.segment<3>(i).noalias() = R.transpose() * Lambda_s_w.segment<3>(i);
    }
    s_ = eta_ - v.head<6>();
  }

  void AdaptiveController::centeringRate(const Eigen::Ref<const VectorXd> & q)
  {
    if (settings_.centering_gain == 0.0)
    {
      phidot_c_.setZero();
      return;
    }
    phidot_c_ = (-settings_.centering_gain * settings_.centering_weight)
                  .cwiseProduct(q.tail(n_) - settings_.centering_mid);
  }

  void AdaptiveController::dlsSolve(const Eigen::Ref<const MatrixXd> & H_em, int k)
  {
    if (settings_.dls_damping > 0.0)
    {
      dls_.compute(H_em);
      dls_.solve(dls_rhs_, k, dls_y_);
      return;
    }
    svd_.compute(H_em);
    const VectorXd & sv = svd_.singularValues();
    if (sv[sv.size() - 1] <= 1e-10 * sv[0])
      throw SingularityError(
        "H_em_hat is rank deficient (singular values " + formatG(sv[sv.size() - 1], 3) + " .. "
        + formatG(sv[0], 3) + "); set dls_damping > 0");
    for (int c = 0; c < k; ++c)
    {
      const VectorXd Ur = (svd_.matrixU().transpose() * dls_rhs_.col(c)).cwiseQuotient(sv);
      dls_y_.col(c).noalias() = svd_.matrixV() * Ur;
    }
  }

  void AdaptiveController::initialState(
    const Eigen::Ref<const VectorXd> & q,
    const Eigen::Ref<const VectorXd> & v,
    const Reference & ref,
    Eigen::Ref<VectorXd> state)
  {
    checkMeasurement(q, v);
    outputReference(q, v, ref);
    checkSize(state.size(), stateSize(), "state");
    state.head(p_) = settings_.a_hat0;
    if (settings_.reading == Reading::Printed)
      return;
    regressor_.update(q, v);
    regressor_.inertia(settings_.a_hat0, H_hat_);
    dls_rhs_.col(0).noalias() = H_hat_.topLeftCorner<6, 6>() * eta_;
    dlsSolve(H_hat_.topRightCorner(6, n_), 1);
    state.tail(n_) = -dls_y_.col(0);
  }

  void AdaptiveController::compute(
    const Eigen::Ref<const VectorXd> & q,
    const Eigen::Ref<const VectorXd> & v,
    const Reference & ref,
    const Eigen::Ref<const VectorXd> & state,
    ControlOutput & out)
  {
    const int n = n_, p = p_;
    checkMeasurement(q, v);
    checkStateSize(state.size(), stateSize(), "state");
    checkFinite(state, "state");
    const auto a_hat = state.head(p);
    const auto phidot = v.tail(n);

    // (9), (10): reference output velocity/acceleration and the Cartesian term, LOCAL
    outputReference(q, v, ref);

    Regressor & R = regressor_;
    R.update(q, v);
    // the estimated inertia: its coupling block H_em for (11), and H_hat x products for (12)
    // (the printed reading's (11b) needs H_e too: the whole matrix)
    if (settings_.reading == Reading::Exact)
      R.couplingInertia(a_hat, H_em_);
    else
    {
      R.inertia(a_hat, H_hat_);
      H_em_ = H_hat_.topRightCorner(6, n);
    }
    const MatrixXd & H_em = H_em_;

    // (11): joint reference velocity and acceleration
    if (settings_.reading == Reading::Exact)
      phidot_r_ = state.tail(n);
    else
    {
      dls_rhs_.col(0).noalias() = H_hat_.topLeftCorner<6, 6>() * eta_; // (11b)
      dlsSolve(H_em, 1);
      phidot_r_ = -dls_y_.col(0);
    }
    v_r_ << eta_, phidot_r_;
    a_r_ << etadot_, VectorXd::Zero(n); // [etadot; 0] until phiddot_r is known
    // b = H_hat [etadot; 0] + C_hat v_r; its top rows are H_e etadot + c_e eta + c_em phidot_r
    R.setReferenceVelocity(v_r_);
    R.setReferenceAcceleration(a_r_);
    R.effort(a_hat, b_);
    if (settings_.reading == Reading::Exact)
      dls_rhs_.col(0) = b_.head<6>() + Lambda_s_;
    else
    { // (11a) as printed: c_em with the measured phidot
      v_printed_ << eta_, phidot;
      R.setReferenceVelocity(v_printed_);
      R.setReferenceAcceleration(a_r_);
      R.effort(a_hat, rhs_full_);
      dls_rhs_.col(0) = rhs_full_.head<6>() + Lambda_s_;
      R.setReferenceVelocity(v_r_);
    }
    if (settings_.nullspace_gain > 0.0)
    {
      // null-space term N K_n (phidot_c - phidot_r), N = I - H_em^+ H_em; both right-hand
      // sides in one solve (N y = y - H_em^+ H_em y)
      centeringRate(q);
      y_ = phidot_c_ - phidot_r_;
      dls_rhs_.col(1).noalias() = H_em.lazyProduct(y_);
      dlsSolve(H_em, 2);
      phiddot_r_ = -dls_y_.col(0) + settings_.nullspace_gain * (y_ - dls_y_.col(1));
    }
    else
    {
      dlsSolve(H_em, 1);
      phiddot_r_ = -dls_y_.col(0); // (11a)
    }
    a_r_.tail(n) = phiddot_r_;

    // (14) and (12): tau = H_em^T etadot + H_m phiddot_r + c_me eta + c_m phidot_r + Λ_q s_q
    s_q_ = phidot_r_ - phidot;
    x_.tail(n) = phiddot_r_; // x_ = [0; phiddot_r]: H_hat x_ = [H_em; H_m] phiddot_r
    R.inertiaTimes(x_, Hx_);
    tau_inv_ = b_.tail(n) + Hx_.tail(n);
    if (Lambda_q_diagonal_)
      tau_inv_ += Lambda_q_inv_diag_.cwiseProduct(s_q_);
    else
      tau_inv_.noalias() += Lambda_q_inv_ * s_q_;
    out.tau.resize(n);
    out.tau = -tau_inv_.reverse();

    // (13): a_hat_dot = Γ⁻¹ (Y^T s + Z^T s_q), [Y; Z] at a_r, [s; s_q] = v_r - v
    if (settings_.adapt)
    {
      R.setReferenceAcceleration(a_r_);
      u_ = v_r_ - v;
      R.regressorTranspose(u_, regressor_u_);
      if (Gamma_inv_diagonal_)
        a_hat_dot_ = Gamma_inv_diag_.cwiseProduct(regressor_u_);
      else
        a_hat_dot_.noalias() = settings_.Gamma_inv * regressor_u_;
    }
    else
      a_hat_dot_.setZero();
    out.state_derivative.resize(stateSize());
    out.state_derivative.head(p) = a_hat_dot_;
    if (settings_.reading == Reading::Exact)
      out.state_derivative.tail(n) = phiddot_r_;
    out.reference_velocity.resize(nv_);
    out.reference_velocity = v_r_;
  }

  void AdaptiveController::initialState(
    const Measurement & measurement, const Reference & reference, VectorXd & state)
  {
    state.resize(stateSize());
    initialState(measurement.q, measurement.v, reference, state);
  }

  void AdaptiveController::compute(
    double /*t*/,
    const Measurement & measurement,
    const Reference & reference,
    const Eigen::Ref<const VectorXd> & state,
    ControlOutput & out)
  {
    compute(measurement.q, measurement.v, reference, state, out);
  }

  void AdaptiveController::parameterEstimate(
    double /*t*/, const Eigen::Ref<const VectorXd> & state, Eigen::Ref<VectorXd> a_hat)
  {
    a_hat = state.head(p_);
  }

  double AdaptiveController::timeCompute(
    const Eigen::Ref<const VectorXd> & q,
    const Eigen::Ref<const VectorXd> & v,
    const Reference & ref,
    const Eigen::Ref<const VectorXd> & state,
    int calls,
    int repeat)
  {
    ControlOutput out;
    compute(q, v, ref, state, out); // the warm-up, and the outputs sized
    return medianTime([&]() { compute(q, v, ref, state, out); }, calls, repeat);
  }

} // namespace ffadapt
