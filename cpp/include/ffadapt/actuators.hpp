//
// ffadapt compiled core: from commanded to applied joint torque, saturation, noise and a
// first-order lag (ffadapt/sim/actuators.py: ActuatorModel, Actuators).
//

#ifndef FFADAPT_ACTUATORS_HPP
#define FFADAPT_ACTUATORS_HPP

#include "ffadapt/fwd.hpp"
#include "ffadapt/noise.hpp"

#include <memory>

namespace ffadapt
{
  /// \brief Joint actuators, named as ffadapt.sim.actuators.ActuatorModel's fields (checked
  ///        there; its seed makes the noise stream).
  struct ActuatorModel
  {
    bool saturate = true;      ///< clip commands at the effort limits
    double torque_noise = 0.0; ///< σ_τ of the white noise added per control sample [N m]
    double lag = 0.0;          ///< time constant T of the first-order lag [s] (0: none)
  };

  ///
  /// \brief The state of an ActuatorModel over one run, call for call as the Python
  ///        Actuators (its module docstring gives the model): torques in URDF order [N m].
  ///
  /// The noise of control sample k is row k of the stream (width n), drawn at every sample
  /// whatever the level.
  ///
  class Actuators
  {
  public:
    /// \param[in] effort (n,) effort limits, URDF order [N m] (inf: unlimited), > 0.
    Actuators(
      const ActuatorModel & model,
      const Eigen::Ref<const VectorXd> & effort,
      std::shared_ptr<NoiseStream> noise);

    const ActuatorModel & model() const
    {
      return model_;
    }

    /// \brief Start a new run: applied torque zero, counters zero, the stream's first row.
    void reset();

    /// \brief Take the command of the sample starting at t [s] (saturated, counted, noisy).
    void command(double t, const Eigen::Ref<const VectorXd> & tau);

    /// \brief The command clipped at the limits (if saturating), the sample counted as
    ///        saturated when it was clipped.
    void count(const Eigen::Ref<const VectorXd> & tau, Eigen::Ref<VectorXd> out);

    /// \brief The clipped command alone (continuous mode, at every RK4 stage).
    void saturate(const Eigen::Ref<const VectorXd> & tau, Eigen::Ref<VectorXd> out) const;

    /// \brief The applied torque at time t within the current sample.
    void applied(double t, Eigen::Ref<VectorXd> out) const;

    long saturatedSamples() const
    {
      return saturated_samples_;
    }
    const VectorXl & saturatedPerJoint() const
    {
      return saturated_per_joint_;
    }

  private:
    ActuatorModel model_;
    VectorXd effort_;
    std::shared_ptr<NoiseStream> noise_;
    long saturated_samples_ = 0;
    VectorXl saturated_per_joint_;
    VectorXd applied_, target_, clipped_; // τ at the start of the sample, τ_n, workspace
    double t0_ = 0.0;
  };

} // namespace ffadapt

#endif // FFADAPT_ACTUATORS_HPP
