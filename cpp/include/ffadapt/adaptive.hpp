//
// ffadapt compiled core: the paper's acceleration-free adaptive controller, eqs. (9)-(14)
// (ffadapt/control/adaptive.py, same names, same two readings).
//

#ifndef FFADAPT_ADAPTIVE_HPP
#define FFADAPT_ADAPTIVE_HPP

#include "ffadapt/controller.hpp"
#include "ffadapt/dls.hpp"
#include "ffadapt/fwd.hpp"
#include "ffadapt/regressor.hpp"
#include "ffadapt/signals.hpp"

#include <Eigen/SVD>

namespace ffadapt
{
  /// \brief (11) as the exact-passivity reading (phidot_r a controller state) or as printed.
  enum class Reading
  {
    Exact,
    Printed
  };

  ///
  /// \brief Gains and options of the controller, named as the Python controller holds them
  ///        (ffadapt/control/adaptive.py: its gains K_v, Lambda, Lambda_q, Gamma_inv and its
  ///        public attributes), joint quantities in URDF order and sign unless said.
  ///
  /// Their values are checked by the Python controller's constructor; the C++ one checks only
  /// the sizes (std::invalid_argument, one line).
  ///
  struct ControllerSettings
  {
    MatrixXd K_v;       ///< (6, 6) (9) output error gain [1/s]
    MatrixXd Lambda;    ///< (6, 6) (11) Cartesian reference-error gain
    MatrixXd Lambda_q;  ///< (n, n) (12) joint reference-error gain, URDF joint order
    MatrixXd Gamma_inv; ///< (p, p) (13) adaptation gain
    VectorXd a_hat0;    ///< (p,) initial estimate (the planned model)
    bool adapt = true;  ///< integrate (13); false freezes a_hat (the non-adaptive baseline)
    Reading reading = Reading::Exact;
    double dls_damping = 1e-6;   ///< λ of the damped least-squares inverse [kg m]
    double nullspace_gain = 0.0; ///< K_n [1/s]
    double centering_gain = 0.0; ///< K_c [rad^2/s]
    /// (n,) joint-range middle of the centring rate [rad], inverted chain's coordinates
    /// (φ' = -reversed(φ))
    VectorXd centering_mid;
    /// (n,) weight 1/half-range² of the centring rate [1/rad²], inverted chain's order; 0 for
    /// an unlimited joint
    VectorXd centering_weight;
  };

  ///
  /// \brief Eqs. (9)-(14) on the inverted chain, LOCAL frame; read beside §III-A and the
  ///        Python reference's module docstring (frames, readings, DLS residual).
  ///
  /// State: [a_hat (p), phidot_r (n)] in the exact reading, [a_hat] in the printed one.
  /// All workspaces are allocated by the constructor; compute() allocates nothing.
  ///
  class AdaptiveController : public Controller
  {
  public:
    AdaptiveController(const Regressor & regressor, const ControllerSettings & settings);

    int n() const
    {
      return n_;
    }
    int p() const
    {
      return p_;
    }
    int stateSize() const
    {
      return p_ + (settings_.reading == Reading::Exact ? n_ : 0);
    }
    const ControllerSettings & settings() const
    {
      return settings_;
    }

    // the closed loop's interface (Controller): the measurement's q and v, the state's first
    // p entries as the estimate
    int parameterCount() const override
    {
      return p_;
    }
    void initialState(
      const Measurement & measurement, const Reference & reference, VectorXd & state) override;
    void compute(
      double t,
      const Measurement & measurement,
      const Reference & reference,
      const Eigen::Ref<const VectorXd> & state,
      ControlOutput & out) override;
    void parameterEstimate(
      double t, const Eigen::Ref<const VectorXd> & state, Eigen::Ref<VectorXd> a_hat) override;

    /// \brief [a_hat0, phidot_r(0)] with phidot_r(0) = -H_em^+ H_e eta(0) (11b); [a_hat0] in
    ///        the printed reading.
    void initialState(
      const Eigen::Ref<const VectorXd> & q,
      const Eigen::Ref<const VectorXd> & v,
      const Reference & ref,
      Eigen::Ref<VectorXd> state);

    /// \brief Torques (12), reference velocity, and the state rate: (13) and phiddot_r (11a).
    ///
    /// \param[in] q (7+n,) measured end-effector pose and joint angles of the inverted chain.
    /// \param[in] v (6+n,) measured end-effector twist (LOCAL) and joint rates.
    /// \param[in] ref desired end-effector motion (world frame).
    /// \param[in] state controller state (stateSize()).
    /// \param[out] out torques and rates (sized by the constructor's caller or here once).
    void compute(
      const Eigen::Ref<const VectorXd> & q,
      const Eigen::Ref<const VectorXd> & v,
      const Reference & ref,
      const Eigen::Ref<const VectorXd> & state,
      ControlOutput & out);

    /// \brief Median time [s] of one compute() at (q, v, ref, state), over repeat samples of
    ///        calls calls each.
    double timeCompute(
      const Eigen::Ref<const VectorXd> & q,
      const Eigen::Ref<const VectorXd> & v,
      const Reference & ref,
      const Eigen::Ref<const VectorXd> & state,
      int calls,
      int repeat);

  private:
    /// \brief Check the measurement as the Python reference does (StateError messages).
    void checkMeasurement(
      const Eigen::Ref<const VectorXd> & q, const Eigen::Ref<const VectorXd> & v) const;

    /// \brief (9)-(10) in the world frame, returned in the LOCAL frame with exact derivative:
    ///        eta_L = R^T eta_w, etadot_L = R^T etadot_w - omega_L x eta_L (blockwise), and
    ///        the Cartesian term R^T Λ s_w (s_w = twist_d + K_v x_tilde - xdot_w).
    void outputReference(
      const Eigen::Ref<const VectorXd> & q,
      const Eigen::Ref<const VectorXd> & v,
      const Reference & ref);

    /// \brief The joint-centring rate phidot_c = -K_c W (φ' - φ'_mid) [rad/s].
    void centeringRate(const Eigen::Ref<const VectorXd> & q);

    /// \brief dls_y_ = H_em^+ dls_rhs_ for its first k columns, H_em^+ = H_em^T (H_em H_em^T +
    ///        λ² I)^-1: for λ > 0 the minimum-norm solution of [H_em, λ I] y = r
    ///        (DampedLeastSquares, the LAPACK gels of the reference), for λ = 0 the
    ///        pseudo-inverse from the SVD (SingularityError when rank deficient).
    void dlsSolve(const Eigen::Ref<const MatrixXd> & H_em, int k);

    Regressor regressor_;
    ControllerSettings settings_;
    int n_, p_, nv_;
    Matrix6d K_v_, Lambda_; // settings_.K_v and Lambda at their fixed size
    MatrixXd Lambda_q_inv_; // Λ_q on the inverted chain (reversed in both indices)
    // a diagonal Λ_q or Γ⁻¹ (the paper's, every scenario's) is applied as its diagonal: the
    // same numbers, without a dense matrix-vector product
    bool Lambda_q_diagonal_, Gamma_inv_diagonal_;
    VectorXd Lambda_q_inv_diag_, Gamma_inv_diag_;

    // workspaces
    Vector6d eta_, etadot_, s_, Lambda_s_;
    MatrixXd H_hat_;
    VectorXd phidot_r_, v_r_, a_r_, v_printed_, b_, rhs_full_, phiddot_r_, s_q_, u_, y_, phidot_c_;
    VectorXd a_hat_dot_, regressor_u_, tau_inv_, x_, Hx_;
    MatrixXd H_em_;
    Eigen::Matrix<double, 6, 2> dls_rhs_;
    Eigen::Matrix<double, Eigen::Dynamic, 2> dls_y_; // (n, 2) solutions
    DampedLeastSquares dls_;
    Eigen::JacobiSVD<MatrixXd> svd_;
  };

} // namespace ffadapt

#endif // FFADAPT_ADAPTIVE_HPP
