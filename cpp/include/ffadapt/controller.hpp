//
// ffadapt compiled core: the interface between the closed loop and a controller
// (ffadapt/control/controller.py, Controller).
//

#ifndef FFADAPT_CONTROLLER_HPP
#define FFADAPT_CONTROLLER_HPP

#include "ffadapt/fwd.hpp"
#include "ffadapt/signals.hpp"

namespace ffadapt
{
  ///
  /// \brief A torque controller the closed loop calls: the built-in AdaptiveController, or a
  ///        Python ffadapt.control.Controller called back through the bindings.
  ///
  /// The loop hands it only the measurement and the desired motion and takes back torques
  /// and the rate of the controller's own continuous state, which the loop integrates
  /// (inside RK4 in continuous mode, by zero-order hold in sampled mode). Errors end the run:
  /// a Stop with its category, SingularityError, StateError or any other std::exception
  /// (mapped as the Python loop maps the Python ones).
  ///
  class Controller
  {
  public:
    virtual ~Controller() = default;

    /// \brief Entries of the parameter estimate the state holds (0 if none): the columns of
    ///        the run file's a_hat.
    virtual int parameterCount() const = 0;

    /// \brief The state at the start of a run, sized by the controller.
    virtual void initialState(
      const Measurement & measurement, const Reference & reference, VectorXd & state) = 0;

    /// \brief Torques and the state's rate at one instant.
    virtual void compute(
      double t,
      const Measurement & measurement,
      const Reference & reference,
      const Eigen::Ref<const VectorXd> & state,
      ControlOutput & out) = 0;

    /// \brief The parameter estimate held in ``state`` (parameterCount() entries), for the
    ///        record at loop time t.
    virtual void parameterEstimate(
      double t, const Eigen::Ref<const VectorXd> & state, Eigen::Ref<VectorXd> a_hat) = 0;

    /// \brief Whether calls need the Python interpreter (then a run keeps the GIL).
    virtual bool needsPython() const
    {
      return false;
    }
  };

} // namespace ffadapt

#endif // FFADAPT_CONTROLLER_HPP
