//
// ffadapt compiled core: the actuators.
//

#include "ffadapt/actuators.hpp"

#include <cmath>

namespace ffadapt
{
  Actuators::Actuators(
    const ActuatorModel & model,
    const Eigen::Ref<const VectorXd> & effort,
    std::shared_ptr<NoiseStream> noise)
  : model_(model)
  , effort_(effort)
  , noise_(std::move(noise))
  {
    const Eigen::Index n = effort_.size();
    for (Eigen::Index i = 0; i < n; ++i)
      if (!(effort_[i] > 0.0))
        throw std::invalid_argument("effort: the limits must be positive");
    if (!noise_ || noise_->width() != n)
      throw std::invalid_argument(
        "actuator noise stream: width " + std::to_string(noise_ ? noise_->width() : 0)
        + " but the model draws " + std::to_string(n) + " numbers a sample");
    saturated_per_joint_.setZero(n);
    applied_.setZero(n);
    target_.setZero(n);
    clipped_.setZero(n);
  }

  void Actuators::reset()
  {
    noise_->reset();
    saturated_samples_ = 0;
    saturated_per_joint_.setZero();
    applied_.setZero();
    target_.setZero();
    t0_ = 0.0;
  }

  void Actuators::count(const Eigen::Ref<const VectorXd> & tau, Eigen::Ref<VectorXd> out)
  {
    out = tau;
    if (!model_.saturate)
      return;
    bool any = false;
    for (Eigen::Index i = 0; i < tau.size(); ++i)
      if (std::abs(tau[i]) > effort_[i])
      {
        any = true;
        ++saturated_per_joint_[i];
        out[i] = std::min(std::max(tau[i], -effort_[i]), effort_[i]); // np.clip
      }
    if (any)
      ++saturated_samples_;
  }

  void Actuators::saturate(const Eigen::Ref<const VectorXd> & tau, Eigen::Ref<VectorXd> out) const
  {
    out = tau;
    if (!model_.saturate)
      return;
    for (Eigen::Index i = 0; i < tau.size(); ++i)
      out[i] = std::min(std::max(tau[i], -effort_[i]), effort_[i]);
  }

  void Actuators::applied(double t, Eigen::Ref<VectorXd> out) const
  {
    if (model_.lag == 0.0)
    {
      out = target_;
      return;
    }
    const double decay = std::exp(-(t - t0_) / model_.lag);
    out = target_ + (applied_ - target_) * decay;
  }

  void Actuators::command(double t, const Eigen::Ref<const VectorXd> & tau)
  {
    if (model_.lag > 0.0)
      applied(t, applied_); // the lag's state where the last sample left it
    count(tau, clipped_);
    // drawn at every sample, also with zero noise, for a sequence that the level only scales
    const Eigen::Map<const VectorXd> noise(noise_->next(), effort_.size());
    target_ = clipped_ + model_.torque_noise * noise;
    t0_ = t;
    if (model_.lag == 0.0)
      applied_ = target_;
  }

} // namespace ffadapt
