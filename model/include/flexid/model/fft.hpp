#pragma once
// FFTW (libfftw3), wrapped once for the whole tree (the frequency-response estimates of ident/,
// the multisine phase design of datasets/): real-to-complex and complex-to-real transforms of
// one length with their buffers and plans, made once and executed many times (no allocation per
// transform). FFTW's planner is not thread-safe; plans are made and destroyed under one lock,
// executed freely. In model/ because it is the library both of those users stand on.
#include <complex>
#include <cstddef>

namespace flexid::model {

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

/// The inverse of RealFft without its 1/n: x_t = sum over the full spectrum of X_k exp(+2 pi i k
/// t / n), given the n / 2 + 1 non-negative bins (the rest are their conjugates).
class RealInverseFft {
 public:
  explicit RealInverseFft(int n);
  ~RealInverseFft();
  RealInverseFft(const RealInverseFft&) = delete;
  RealInverseFft& operator=(const RealInverseFft&) = delete;

  int size() const { return n_; }
  int bins() const { return n_ / 2 + 1; }
  /// The n / 2 + 1 bins (fill, then execute(); FFTW's c2r overwrites them).
  std::complex<double>* input() { return in_; }
  const double* output() const { return out_; }
  void execute();

 private:
  int n_;
  std::complex<double>* in_ = nullptr;
  double* out_ = nullptr;
  void* plan_ = nullptr;
};

}  // namespace flexid::model
