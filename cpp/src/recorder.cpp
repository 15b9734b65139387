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
    /// A key the core records: its quantity and per-row width (0: a number, shape ();
    /// -1: n; -2: p).
    struct Known
    {
      const char * name;
      Quantity quantity;
      int width;
    };

    const Known KNOWN[] = {
      {"t", Quantity::t, 0},
      {"base_pose", Quantity::base_pose, 7},
      {"base_twist", Quantity::base_twist, 6},
      {"phi", Quantity::phi, -1},
      {"dphi", Quantity::dphi, -1},
      {"tau", Quantity::tau, -1},
      {"ee_pose", Quantity::ee_pose, 7},
      {"ee_twist", Quantity::ee_twist, 6},
      {"ee_pose_des", Quantity::ee_pose_des, 7},
      {"ee_twist_des", Quantity::ee_twist_des, 6},
      {"a_hat", Quantity::a_hat, -2},
      {"lyapunov", Quantity::lyapunov, 0},
      {"lyapunov_paper", Quantity::lyapunov_paper, 0},
      {"momentum", Quantity::momentum, 6},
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
      const Eigen::Index width = known->width == -1 ? n : known->width == -2 ? p : known->width;
      const std::vector<Eigen::Index> expected =
        width == 0 ? std::vector<Eigen::Index>() : std::vector<Eigen::Index>{width};
      if (key.second != expected)
        throw std::invalid_argument(
          "run-file key '" + name + "': shape " + shapeString(key.second)
          + " but the compiled core records " + shapeString(expected));
      slot_[q] = static_cast<int>(columns_.size());
      columns_.push_back(
        Column{name, known->quantity, std::max<Eigen::Index>(width, 1), width == 0, RowMatrixXd()});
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
