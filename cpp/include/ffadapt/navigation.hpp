//
// ffadapt compiled core: a servicer's sensors at their own rates and latencies, and its
// navigation filter (ffadapt/sim/navigation.py: ServicerSensors, ServicerSensorModel).
//

#ifndef FFADAPT_NAVIGATION_HPP
#define FFADAPT_NAVIGATION_HPP

#include "ffadapt/plant.hpp"
#include "ffadapt/sensors.hpp"

namespace ffadapt
{
  ///
  /// \brief The settings of a servicer's sensors and filter as the Python model of one run
  ///        computed them (ffadapt.sim.navigation.ServicerSensorModel: its noise levels,
  ///        frame spacing and latency in control periods, filter gains and the joint-rate
  ///        filter's second-order section), named as there.
  ///
  struct ServicerSensors
  {
    double vision_position = 0.0;   ///< [m]
    double vision_attitude = 0.0;   ///< [rad]
    double gyro_noise = 0.0;        ///< [rad/s]
    double gyro_bias = 0.0;         ///< [rad/s/√s]
    double joint_angle = 0.0;       ///< [rad]
    long encoder_counts = 0;        ///< per revolution (0: no quantisation)
    int latency = 1;                ///< control periods from sampling gyro and encoders to use
    double dt = 1e-3;               ///< the control period [s]
    int frame_every = 1;            ///< control periods between vision frames (>= 1)
    int frame_latency = 0;          ///< control periods from a frame's exposure to its use
    double gain_attitude = 0.0;     ///< the attitude's correction per frame
    double alpha = 0.0, beta = 0.0; ///< the α-β tracker's gains [-, 1/s]
    /// (1, 6) the joint rates' and the gyro's filter (b0 b1 b2 a0 a1 a2, a0 = 1),
    /// scipy.signal.butter's sos
    RowMatrixXd sos;
    /// (1, 2) the filter's memory at rest under a unit input (scipy.signal.sosfilt_zi): the
    /// gyro's channels start there, times the first reading
    RowMatrixXd zi_step;
  };

  ///
  /// \brief Samples the servicer's sensors and runs its navigation filter, step for step as
  ///        ffadapt.sim.navigation.ServicerSensorModel (whose module docstring gives the model).
  ///
  /// The noise of sample k is row k of the stream, in the Python model's layout: vision
  /// position, vision attitude, gyro, gyro bias increment (3 each), joint angles (n).
  ///
  class ServicerSensorModel : public MeasurementModel
  {
  public:
    /// \param[in] kinematics the robot's plant (its base-rooted state and the base-rooted
    ///            chain's end-effector twist; the masses play no part), copied.
    /// \param[in] noise the stream, of width 12 + n.
    ServicerSensorModel(
      const Plant & kinematics,
      const ServicerSensors & settings,
      std::shared_ptr<NoiseStream> noise);

    void reset() override;
    void measure(
      double t,
      const Eigen::Ref<const VectorXd> & q,
      const Eigen::Ref<const VectorXd> & v,
      Measurement & out) override;

  private:
    struct Raw
    {
      Vector3d gyro;
      VectorXd phi;
    };
    struct Frame
    {
      long k;
      Vector3d position;
      Matrix3d rotation;
    };
    struct Estimate
    {
      Vector3d p;
      Matrix3d R;
    };

    void sample(const Eigen::Ref<const VectorXd> & q, const Eigen::Ref<const VectorXd> & v);

    Plant kinematics_;
    ServicerSensors s_;
    std::shared_ptr<NoiseStream> noise_;
    int n_;
    long k_;
    bool started_, have_prev_;
    Vector3d bias_, p_, v_;
    Matrix3d R_;
    VectorXd phi_prev_, x_, rates_, zi0_, zi1_, q_b_, v_b_, q_base_, v_base_, v_ee_;
    Ring<Raw> raw_;
    Ring<Frame> frames_;
    Ring<Estimate> history_;
  };

} // namespace ffadapt

#endif // FFADAPT_NAVIGATION_HPP
