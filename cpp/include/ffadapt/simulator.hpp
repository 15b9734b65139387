//
// ffadapt compiled core: fixed-step closed loop of the plant, a controller, the sensors and
// the actuators; Munthe-Kaas RK4, continuous and sampled modes, the stops
// (ffadapt/sim/loop.py, Simulator).
//

#ifndef FFADAPT_SIMULATOR_HPP
#define FFADAPT_SIMULATOR_HPP

#include "ffadapt/actuators.hpp"
#include "ffadapt/controller.hpp"
#include "ffadapt/fwd.hpp"
#include "ffadapt/plant.hpp"
#include "ffadapt/recorder.hpp"
#include "ffadapt/sensors.hpp"
#include "ffadapt/trajectory.hpp"

#include <functional>
#include <limits>
#include <string>
#include <vector>

namespace ffadapt
{
  /// \brief How the controller runs: inside RK4 (continuous) or at a rate, held (sampled).
  enum class Mode
  {
    Continuous,
    Sampled
  };

  ///
  /// \brief Settings of a run, named as the Python side's: the step, mode and counts of
  ///        RunSettings (ffadapt/sim/settings.py, which checks their values before entry), the
  ///        robot's limits, and what the Lyapunov functions need.
  ///
  struct SimulatorSettings
  {
    double dt = 1e-3; ///< integration step [s]
    Mode mode = Mode::Continuous;
    int substeps = 1;         ///< integration steps per control period (sampled mode), >= 1
    int record_every = 1;     ///< control steps per recorded row, >= 1
    bool check_limits = true; ///< stop when a joint leaves its position limits
    /// (p, p) Γ = (Γ⁻¹)⁻¹ and (p,) the true parameters, for the Lyapunov functions of the
    /// record: both given, or both empty (then those keys are NaN)
    MatrixXd Gamma;
    VectorXd a_true;
    VectorXd lower, upper;                         ///< (n,) position limits, URDF order and sign
    std::vector<std::string> inverted_joint_names; ///< (n,) for the joint-limit message
  };

  /// \brief What a run returns: the rows, and why it stopped early if it did.
  struct RunResult
  {
    Recorder record; ///< the rows filled (record.rows())
    bool complete = true;
    std::string message;     ///< "" if complete
    std::string stop_reason; ///< one of ffadapt.analysis.runfile.STOP_REASONS, "" if complete
    long steps = 0;          ///< integration steps taken
    double wall_time = 0.0;  ///< [s]
    bool has_actuators = false;
    long saturated_samples = 0;   ///< control samples with a clipped command (actuators)
    VectorXl saturated_per_joint; ///< (n,) the same per joint, URDF order (actuators)
  };

  /// \brief Polled every poll_every control steps with the integration steps so far; returns
  ///        true to stop the run as interrupted (e.g. a pending Ctrl-C).
  typedef std::function<bool(long)> Poll;

  ///
  /// \brief Closed loop of a plant (true parameters), a controller, and optionally a sensor
  ///        model (sampled mode) and actuators.
  ///
  /// Integrator: classical RK4 on z = [Θ; v; x_c] (x_c in continuous mode only) from
  /// z0 = [0; v; x_c], the configuration being q ⊕ Θ; stage i at z0 + c_i k_{i-1} returns
  /// k_i = [pullback(Θ_i, v_i); aba(q ⊕ Θ_i, v_i, τ_i); xdot_c,i]; the step is
  /// z0 + dt/6 (k_1 + 2 k_2 + 2 k_3 + k_4). Stops, their categories and messages are the
  /// Python reference's.
  ///
  /// The controller, sensors and actuators are the caller's (referenced, not copied: they
  /// must outlive the simulator); the plant and the trajectory are copied.
  ///
  class Simulator
  {
  public:
    /// \param[in] keys the run-file keys to record and their per-row shapes (Recorder).
    ///
    /// Throws std::invalid_argument (one line) where the sizes do not fit together.
    Simulator(
      const Plant & plant,
      Controller & controller,
      const InclinedCircle & trajectory,
      const SimulatorSettings & settings,
      const RowShapes & keys,
      MeasurementModel * sensors = nullptr,
      Actuators * actuators = nullptr);

    /// \brief Simulate from the inverted-chain state (q0, v0) for ``steps`` integration steps
    ///        (RunSettings.steps on the Python side).
    RunResult run(
      const Eigen::Ref<const VectorXd> & q0,
      const Eigen::Ref<const VectorXd> & v0,
      long steps,
      const Poll & poll = Poll(),
      int poll_every = 200);

    /// \brief Median time [s] of one loop iteration without recording (the controller at t
    ///        and the RK4 step to t + dt, from a fixed state, t advancing by dt a call).
    double timeStep(
      const Eigen::Ref<const VectorXd> & q,
      const Eigen::Ref<const VectorXd> & v,
      const Eigen::Ref<const VectorXd> & xc,
      double t0,
      int calls,
      int repeat);

    /// \brief Whether a run calls into Python (a Python controller): it then keeps the GIL.
    bool needsPython() const
    {
      return controller_->needsPython();
    }

    Plant & plant()
    {
      return plant_;
    }

  private:
    /// The workspaces for a controller state of nx entries.
    void size(Eigen::Index nx);

    /// The measurement of the true state at t: the sensor model's, or the state itself.
    void
    measure(double t, const Eigen::Ref<const VectorXd> & q, const Eigen::Ref<const VectorXd> & v);

    /// The controller's output at (t, q, v, x_c), from the measurement taken now (or the one
    /// in meas_ if ``measured``); throws a Stop on a non-finite state, a controller error or
    /// a non-finite torque.
    void control(
      double t,
      const Eigen::Ref<const VectorXd> & q,
      const Eigen::Ref<const VectorXd> & v,
      const Eigen::Ref<const VectorXd> & xc,
      ControlOutput & out,
      bool measured = false);

    /// tau_inv_ = the applied torque on the inverted chain (reversed, opposite sign).
    void inverted(const VectorXd & tau);

    /// One RK4 step of (q, v[, x_c]) in place; ``held`` the output at (t, q, v, x_c) (the
    /// held torque in sampled mode, the first stage in continuous mode).
    void rk4Step(
      double t,
      double t_end,
      VectorXd & q,
      VectorXd & v,
      VectorXd & xc,
      const ControlOutput & held);

    void record(
      Recorder & rec,
      double t,
      const VectorXd & q,
      const VectorXd & v,
      const ControlOutput & out,
      const VectorXd & xc);

    /// Stop if the state after a step is not finite or beyond a limit.
    void check(double t, const VectorXd & q, const VectorXd & v, const VectorXd & xc) const;

    Plant plant_;
    Controller * controller_;
    InclinedCircle trajectory_;
    SimulatorSettings settings_;
    MeasurementModel * sensors_;
    Actuators * actuators_;
    Recorder recorder_; // the keys, resolved; copied and allocated by run()
    bool lyapunov_;     // Γ and a_true given
    int n_, nv_, nq_, p_;
    Eigen::Index nx_ = -1;
    VectorXd lo_inv_, hi_inv_;

    // workspaces
    Reference ref_;
    double ref_time_ = std::numeric_limits<double>::quiet_NaN(); // the time of ref_
    Measurement meas_;
    ControlOutput stage_out_;
    VectorXd z0_, z_, k_[4], qi_, a_, q_base_, v_base_, tau_, tau_inv_, a_hat_;
  };

} // namespace ffadapt

#endif // FFADAPT_SIMULATOR_HPP
