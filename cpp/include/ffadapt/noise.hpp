//
// ffadapt compiled core: the noise of a run as rows of standard normal numbers
// (ffadapt/sim/noise.py, NoiseStream).
//

#ifndef FFADAPT_NOISE_HPP
#define FFADAPT_NOISE_HPP

#include "ffadapt/fwd.hpp"

#include <functional>

namespace ffadapt
{
  ///
  /// \brief The standard normal numbers of a run, one row of ``width`` per sample, in blocks.
  ///
  /// The numbers are not drawn here: the owner gives a function that fills the next block
  /// (the Python side's ffadapt.sim.noise.NoiseStream, numpy's default_rng(seed) in the
  /// layout its models consume) and one that starts the stream over, so that both backends
  /// read the very same numbers. Row k is sample k's noise.
  ///
  class NoiseStream
  {
  public:
    /// \brief Fills the given (rows, width) block with the next rows of the stream.
    typedef std::function<void(RowMatrixXd &)> Draw;

    /// \param[in] width numbers per row. \param[in] rows rows per block (>= 1).
    /// \param[in] draw fills the next block. \param[in] restart starts the stream over.
    NoiseStream(int width, int rows, Draw draw, std::function<void()> restart);

    int width() const
    {
      return int(block_.cols());
    }

    /// \brief Start over: the first row comes next.
    void reset();

    /// \brief The next row (width() numbers), valid until the next call.
    const double * next();

  private:
    RowMatrixXd block_;
    Eigen::Index row_;
    Draw draw_;
    std::function<void()> restart_;
  };

} // namespace ffadapt

#endif // FFADAPT_NOISE_HPP
