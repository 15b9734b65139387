//
// ffadapt compiled core: the median-of-samples timer of the benchmark's C++ loops
// (ffadapt/studies/bench.py reads the figures; the floors are timed here, without a Python
// call in the loop).
//

#ifndef FFADAPT_TIMING_HPP
#define FFADAPT_TIMING_HPP

#include <algorithm>
#include <chrono>
#include <vector>

namespace ffadapt
{
  ///
  /// \brief Median time [s] of one ``call()``: ``repeat`` samples (at least one), each the mean
  ///        over ``calls`` consecutive calls (at least one).
  ///
  /// The functor is a template argument, so that the call is inlined into the loop as the
  /// hand-written loops had it (no std::function in the timed path). The caller warms up.
  ///
  template<typename Call>
  double medianTime(Call && call, int calls, int repeat)
  {
    const int n = std::max(1, calls);
    std::vector<double> samples(static_cast<size_t>(std::max(1, repeat)));
    for (double & sample : samples)
    {
      const auto start = std::chrono::steady_clock::now();
      for (int c = 0; c < n; ++c)
        call();
      const std::chrono::duration<double> elapsed = std::chrono::steady_clock::now() - start;
      sample = elapsed.count() / n;
    }
    std::nth_element(samples.begin(), samples.begin() + samples.size() / 2, samples.end());
    return samples[samples.size() / 2];
  }

} // namespace ffadapt

#endif // FFADAPT_TIMING_HPP
