//
// ffadapt compiled core: what a controller measures, white noise, bias random walks, encoder
// counts and latency (ffadapt/sim/sensors.py: MeasurementModel, SensorNoise, SensorModel).
//

#ifndef FFADAPT_SENSORS_HPP
#define FFADAPT_SENSORS_HPP

#include "ffadapt/fwd.hpp"
#include "ffadapt/noise.hpp"
#include "ffadapt/ring.hpp"
#include "ffadapt/signals.hpp"

#include <memory>

namespace ffadapt
{
  /// \brief A sensor model over one run: what the controller measures at each control sample
  ///        (ffadapt/sim/sensors.py, MeasurementModel).
  class MeasurementModel
  {
  public:
    virtual ~MeasurementModel() = default;

    /// \brief Start a new run (the same draws again).
    virtual void reset() = 0;

    /// \brief The measurement at sample time t [s] of the true inverted-chain state (q, v).
    virtual void measure(
      double t,
      const Eigen::Ref<const VectorXd> & q,
      const Eigen::Ref<const VectorXd> & v,
      Measurement & out) = 0;
  };

  /// \brief Noise levels of the measured state, named as ffadapt.sim.sensors.SensorNoise's
  ///        fields (checked there).
  struct SensorNoise
  {
    double ee_position = 0.0;              ///< [m]
    double ee_attitude = 0.0;              ///< [rad], per axis of a small rotation vector
    double ee_linear_velocity = 0.0;       ///< [m/s]
    double ee_angular_velocity = 0.0;      ///< [rad/s]
    double ee_angular_velocity_bias = 0.0; ///< [rad/s/√s]
    double joint_angle = 0.0;              ///< [rad]
    double joint_rate = 0.0;               ///< [rad/s]
    double joint_rate_bias = 0.0;          ///< [rad/s/√s]
    long encoder_counts = 0;               ///< per revolution (0: no quantisation)
    int latency = 0;                       ///< whole control periods
  };

  ///
  /// \brief The state with white noise, bias random walks, encoder quantisation and latency
  ///        (ffadapt/sim/sensors.py, SensorModel; its module docstring gives the model).
  ///
  /// The noise of sample k is row k of the stream, in the Python model's layout: position,
  /// attitude, linear and angular velocity (3 each), joint angles, joint rates (n each), the
  /// angular velocity bias increment (3), the joint-rate bias increments (n).
  ///
  class SensorModel : public MeasurementModel
  {
  public:
    /// \param[in] n arm joints. \param[in] control_period Δ [s] (> 0).
    /// \param[in] noise the stream, of width 15 + 3 n.
    SensorModel(
      int n, const SensorNoise & levels, double control_period, std::shared_ptr<NoiseStream> noise);

    void reset() override;
    void measure(
      double t,
      const Eigen::Ref<const VectorXd> & q,
      const Eigen::Ref<const VectorXd> & v,
      Measurement & out) override;

  private:
    void
    sample(double t, const Eigen::Ref<const VectorXd> & q, const Eigen::Ref<const VectorXd> & v);

    int n_;
    SensorNoise levels_;
    double control_period_;
    std::shared_ptr<NoiseStream> noise_;
    Vector3d bias_w_;
    VectorXd bias_dphi_, phi_, dphi_;
    Ring<Measurement> queue_; // the last latency + 1 samples
  };

} // namespace ffadapt

#endif // FFADAPT_SENSORS_HPP
