//
// ffadapt compiled core: the rows a run records, one array per run-file key
// (ffadapt/sim/recording.py, Recorder). The keys and their shapes are the caller's: the
// run-file schema's row_shapes (ffadapt/sim/schema.py), given once, resolved once.
//

#ifndef FFADAPT_RECORDER_HPP
#define FFADAPT_RECORDER_HPP

#include "ffadapt/fwd.hpp"

#include <array>
#include <string>
#include <utility>
#include <vector>

namespace ffadapt
{
  /// \brief What the compiled closed loop can record at a row: one per run-file key it knows,
  ///        named as the key (the schema's meanings and units).
  enum class Quantity
  {
    t,
    base_pose,
    base_twist,
    phi,
    dphi,
    tau,
    ee_pose,
    ee_twist,
    ee_pose_des,
    ee_twist_des,
    a_hat,
    lyapunov,
    lyapunov_paper,
    momentum,
    ee_pose_measured,
    ee_twist_measured,
    phi_measured,
    dphi_measured,
    tau_commanded,
    count ///< the number of quantities, not one
  };

  /// \brief A run-file key and its per-row shape: () for a number, (width,) for a vector.
  typedef std::pair<std::string, std::vector<Eigen::Index>> RowShape;
  typedef std::vector<RowShape> RowShapes;

  ///
  /// \brief Preallocated rows of the given run-file keys, NaN until filled.
  ///
  /// Each key is resolved to its Quantity once, by the constructor; the loop then sets a row
  /// by quantity (an array index, no string), and a quantity without a key is not recorded.
  ///
  class Recorder
  {
  public:
    /// \brief One column of the record.
    struct Column
    {
      std::string name;   ///< the run-file key
      Quantity quantity;  ///< what it holds
      Eigen::Index width; ///< entries a row
      bool scalar;        ///< shape (): one number a row (width 1), returned as (rows,)
      RowMatrixXd data;   ///< (capacity, width)
    };

    /// \param[in] keys the keys and per-row shapes, in the order of the record (the schema's
    ///            row_shapes(n, (), p) items).
    /// \param[in] n arm joints. \param[in] p parameters of a_hat.
    ///
    /// Throws std::invalid_argument (one line) for a key the core does not record, a key given
    /// twice, or a shape other than the one the core records for it.
    Recorder(const RowShapes & keys, int n, int p);

    /// \brief Whether the quantity has a key (what it costs to compute can be skipped if not).
    bool records(Quantity q) const
    {
      return slot_[static_cast<size_t>(q)] >= 0;
    }

    /// \brief Room for ``capacity`` rows, NaN, none filled.
    void allocate(Eigen::Index capacity);

    /// \brief The row being filled gets ``value`` for quantity q (nothing if q has no key).
    template<typename Derived>
    void set(Quantity q, const Eigen::MatrixBase<Derived> & value)
    {
      const int slot = slot_[static_cast<size_t>(q)];
      if (slot >= 0)
        columns_[static_cast<size_t>(slot)].data.row(rows_) = value.transpose();
    }

    /// \brief The row being filled gets the number ``value`` for quantity q.
    void set(Quantity q, double value)
    {
      const int slot = slot_[static_cast<size_t>(q)];
      if (slot >= 0)
        columns_[static_cast<size_t>(slot)].data(rows_, 0) = value;
    }

    /// \brief The row is complete; set() fills the next one.
    void next()
    {
      ++rows_;
    }

    /// \brief Rows filled.
    Eigen::Index rows() const
    {
      return rows_;
    }

    /// \brief The columns, in the order of the keys.
    const std::vector<Column> & columns() const
    {
      return columns_;
    }

  private:
    std::vector<Column> columns_;
    std::array<int, static_cast<size_t>(Quantity::count)> slot_; // column of each, or -1
    Eigen::Index rows_ = 0;
  };

} // namespace ffadapt

#endif // FFADAPT_RECORDER_HPP
