//
// ffadapt compiled core: the noise streams.
//

#include "ffadapt/noise.hpp"

#include <algorithm>

namespace ffadapt
{
  NoiseStream::NoiseStream(int width, int rows, Draw draw, std::function<void()> restart)
  : block_(RowMatrixXd::Zero(std::max(1, rows), std::max(0, width)))
  , row_(std::max(1, rows))
  , draw_(std::move(draw))
  , restart_(std::move(restart))
  {
    if (width < 0)
      throw std::invalid_argument("noise stream: width must be >= 0");
    if (!draw_ || !restart_)
      throw std::invalid_argument("noise stream: a draw and a restart function are needed");
  }

  void NoiseStream::reset()
  {
    restart_();
    row_ = block_.rows(); // the next row comes from a new block
  }

  const double * NoiseStream::next()
  {
    if (row_ == block_.rows())
    {
      draw_(block_);
      if (!block_.allFinite())
        throw std::runtime_error("noise stream: the drawn block has a non-finite entry");
      row_ = 0;
    }
    return block_.row(row_++).data();
  }

} // namespace ffadapt
