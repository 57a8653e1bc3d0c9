#pragma once
// FFTW (libfftw3), wrapped once: a real-to-complex transform of one length with its buffers and
// plan, made once and executed many times (no allocation per transform). FFTW's planner is not
// thread-safe; plans are made and destroyed under one lock, executed freely.
#include <complex>
#include <cstddef>

namespace flexid::ident::detail {

class RealFft {
 public:
  /// n >= 1 samples in, n / 2 + 1 bins out. Throws std::bad_alloc when FFTW cannot allocate.
  explicit RealFft(int n);
  ~RealFft();
  RealFft(const RealFft&) = delete;
  RealFft& operator=(const RealFft&) = delete;

  int size() const { return n_; }
  int bins() const { return n_ / 2 + 1; }
  /// The n input samples (fill, then execute()).
  double* input() { return in_; }
  /// The transform of the input: X_k = sum_t x_t exp(-2 pi i k t / n), k = 0 .. n / 2.
  const std::complex<double>* output() const { return out_; }
  void execute();

 private:
  int n_;
  double* in_ = nullptr;
  std::complex<double>* out_ = nullptr;
  void* plan_ = nullptr;
};

}  // namespace flexid::ident::detail
