//
// ffadapt compiled core: a fixed-capacity ring of values, Python's deque(maxlen=...) without
// allocation after construction (the sensors' latency buffers and histories).
//

#ifndef FFADAPT_RING_HPP
#define FFADAPT_RING_HPP

#include <stdexcept>
#include <vector>

namespace ffadapt
{
  /// \brief The last ``capacity`` values pushed; push_back drops the oldest when full, as
  ///        a deque with maxlen does. Index 0 is the oldest.
  template<typename T>
  class Ring
  {
  public:
    /// \param[in] capacity (>= 1). \param[in] prototype a value of the right sizes, copied
    ///            into every slot (so that assigning to a slot never allocates).
    Ring(size_t capacity, const T & prototype)
    : slots_(capacity < 1 ? 1 : capacity, prototype)
    {
    }

    size_t size() const
    {
      return size_;
    }
    size_t capacity() const
    {
      return slots_.size();
    }
    bool empty() const
    {
      return size_ == 0;
    }
    void clear()
    {
      first_ = size_ = 0;
    }

    /// \brief The slot the next value goes into (the oldest one is dropped if full); fill
    ///        it, it is then the newest.
    T & push_back()
    {
      if (size_ == slots_.size())
        first_ = (first_ + 1) % slots_.size();
      else
        ++size_;
      return back();
    }

    /// \brief Drop the oldest value (the ring must not be empty).
    void pop_front()
    {
      if (size_ == 0)
        throw std::logic_error("Ring::pop_front on an empty ring");
      first_ = (first_ + 1) % slots_.size();
      --size_;
    }

    T & operator[](size_t i)
    {
      return slots_[(first_ + i) % slots_.size()];
    }
    T & front()
    {
      return (*this)[0];
    }
    T & back()
    {
      return (*this)[size_ - 1];
    }

  private:
    std::vector<T> slots_;
    size_t first_ = 0, size_ = 0;
  };

} // namespace ffadapt

#endif // FFADAPT_RING_HPP
