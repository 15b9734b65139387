//
// ffadapt compiled core: common types and errors.
//
// The core mirrors the package's Python reference (the modules cpp/README.md names beside
// each header) name for name; it knows nothing of Python. Sizes: n arm joints, nv = 6 + n, nq = 7 +
// n, p = 10 x (number of uncertain bodies).
//

#ifndef FFADAPT_FWD_HPP
#define FFADAPT_FWD_HPP

#include <Eigen/Core>

#include <cstdio>
#include <exception>
#include <stdexcept>
#include <string>

namespace ffadapt
{
  typedef Eigen::Vector3d Vector3d;
  typedef Eigen::Matrix3d Matrix3d;
  typedef Eigen::Matrix<double, 6, 1> Vector6d;
  typedef Eigen::Matrix<double, 7, 1> Vector7d;
  typedef Eigen::Matrix<double, 10, 1> Vector10d;
  typedef Eigen::Matrix<double, 6, 6> Matrix6d;
  typedef Eigen::Matrix<double, 10, 10> Matrix10d;
  typedef Eigen::Matrix<double, 6, 10> Matrix6x10d;
  typedef Eigen::Matrix<double, 6, Eigen::Dynamic> Matrix6Xd;
  typedef Eigen::VectorXd VectorXd;
  typedef Eigen::MatrixXd MatrixXd;
  typedef Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> RowMatrixXd;
  typedef Eigen::Matrix<long, Eigen::Dynamic, 1> VectorXl;

  /// \brief The coupling inertia H_em_hat is rank deficient and no damping is set
  ///        (Python: ffadapt.exceptions.SingularityError).
  class SingularityError : public std::runtime_error
  {
  public:
    using std::runtime_error::runtime_error;
  };

  /// \brief A controller input that the Python reference refuses with a StateError (its
  ///        message is the StateError's, "name: problem").
  class StateError : public std::invalid_argument
  {
  public:
    using std::invalid_argument::invalid_argument;
  };

  /// \brief Ends a run early with a message and its category, one of
  ///        ffadapt.analysis.runfile.STOP_REASONS (ffadapt/sim/loop.py: _Stop). Thrown by the
  ///        closed loop's parts, caught by Simulator::run, which keeps the rows.
  class Stop : public std::runtime_error
  {
  public:
    Stop(const std::string & reason, const std::string & message)
    : std::runtime_error(message)
    , reason(reason)
    {
    }

    std::string reason;
  };

  /// \brief An error that the closed loop does not turn into a stop: it ends the run and is
  ///        rethrown to the caller as it was (a Python controller's SystemExit; the Python
  ///        loop lets such errors propagate too).
  class Propagate : public std::exception
  {
  public:
    explicit Propagate(std::exception_ptr error)
    : error(std::move(error))
    {
    }

    const char * what() const noexcept override
    {
      return "an error that propagates out of the closed loop";
    }

    std::exception_ptr error;
  };

  /// \brief ``x`` formatted as printf's %.*g, which is Python's format(x, ".6g") for digits 6.
  inline std::string formatG(double x, int digits = 6)
  {
    char buf[64];
    std::snprintf(buf, sizeof(buf), "%.*g", digits, x);
    return buf;
  }

  /// \brief Throw std::invalid_argument("name: shape (size,) but expected (expected,)") unless
  ///        size == expected.
  inline void checkSize(Eigen::Index size, Eigen::Index expected, const char * name)
  {
    if (size != expected)
      throw std::invalid_argument(
        std::string(name) + ": shape (" + std::to_string(size) + ",) but expected ("
        + std::to_string(expected) + ",)");
  }

  /// \brief Throw std::invalid_argument("name: shape (rows, cols) but expected (erows, ecols)")
  ///        unless the shapes are equal.
  inline void checkShape(
    Eigen::Index rows,
    Eigen::Index cols,
    Eigen::Index expected_rows,
    Eigen::Index expected_cols,
    const char * name)
  {
    if (rows != expected_rows || cols != expected_cols)
      throw std::invalid_argument(
        std::string(name) + ": shape (" + std::to_string(rows) + ", " + std::to_string(cols)
        + ") but expected (" + std::to_string(expected_rows) + ", " + std::to_string(expected_cols)
        + ")");
  }

} // namespace ffadapt

#endif // FFADAPT_FWD_HPP
