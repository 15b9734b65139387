//
// ffadapt compiled core: the recorder's keys.
//

#include "ffadapt/recorder.hpp"

#include <algorithm>
#include <limits>

namespace ffadapt
{
  namespace
  {
    /// A key the core records: its quantity and per-row width (SCALAR: a number, shape ();
    /// N: n; P: p; otherwise that many entries).
    struct Known
    {
      const char * name;
      Quantity quantity;
      int width;
    };

    const int SCALAR = -3, N = -1, P = -2;

    const Known KNOWN[] = {
      {"t", Quantity::t, SCALAR},
      {"base_pose", Quantity::base_pose, 7},
      {"base_twist", Quantity::base_twist, 6},
      {"phi", Quantity::phi, N},
      {"dphi", Quantity::dphi, N},
      {"tau", Quantity::tau, N},
      {"ee_pose", Quantity::ee_pose, 7},
      {"ee_twist", Quantity::ee_twist, 6},
      {"ee_pose_des", Quantity::ee_pose_des, 7},
      {"ee_twist_des", Quantity::ee_twist_des, 6},
      {"a_hat", Quantity::a_hat, P},
      {"lyapunov", Quantity::lyapunov, SCALAR},
      {"lyapunov_paper", Quantity::lyapunov_paper, SCALAR},
      {"momentum", Quantity::momentum, 6},
      {"ee_pose_measured", Quantity::ee_pose_measured, 7},
      {"ee_twist_measured", Quantity::ee_twist_measured, 6},
      {"phi_measured", Quantity::phi_measured, N},
      {"dphi_measured", Quantity::dphi_measured, N},
      {"tau_commanded", Quantity::tau_commanded, N},
    };
    static_assert(
      sizeof(KNOWN) / sizeof(KNOWN[0]) == static_cast<size_t>(Quantity::count),
      "one known key per quantity");

    std::string shapeString(const std::vector<Eigen::Index> & shape)
    {
      std::string out = "(";
      for (size_t i = 0; i < shape.size(); ++i)
        out += std::to_string(shape[i]) + (shape.size() == 1 ? "," : i + 1 < shape.size() ? ", " : "");
      return out + ")";
    }
  } // namespace

  Recorder::Recorder(const RowShapes & keys, int n, int p)
  {
    slot_.fill(-1);
    for (const RowShape & key : keys)
    {
      const std::string & name = key.first;
      const Known * known = nullptr;
      for (const Known & k : KNOWN)
        if (name == k.name)
          known = &k;
      if (known == nullptr)
        throw std::invalid_argument(
          "run-file key '" + name + "': the compiled core does not record it");
      const size_t q = static_cast<size_t>(known->quantity);
      if (slot_[q] >= 0)
        throw std::invalid_argument("run-file key '" + name + "' is given twice");
      const bool scalar = known->width == SCALAR;
      const Eigen::Index width = known->width == N ? n : known->width == P ? p : known->width;
      const std::vector<Eigen::Index> expected =
        scalar ? std::vector<Eigen::Index>() : std::vector<Eigen::Index>{width};
      if (key.second != expected)
        throw std::invalid_argument(
          "run-file key '" + name + "': shape " + shapeString(key.second)
          + " but the compiled core records " + shapeString(expected));
      slot_[q] = static_cast<int>(columns_.size());
      columns_.push_back(Column{name, known->quantity, scalar ? 1 : width, scalar, RowMatrixXd()});
    }
  }

  void Recorder::allocate(Eigen::Index capacity)
  {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    for (Column & c : columns_)
      c.data.setConstant(capacity, c.width, nan);
    rows_ = 0;
  }

} // namespace ffadapt
