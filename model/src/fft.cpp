#include "flexid/model/fft.hpp"

#include <fftw3.h>

#include <mutex>
#include <new>

namespace flexid::model {
namespace {
std::mutex& planner_mutex() {
  static std::mutex m;
  return m;
}
}  // namespace

RealFft::RealFft(int n) : n_(n) {
  const std::lock_guard<std::mutex> lock(planner_mutex());
  in_ = static_cast<double*>(fftw_malloc(sizeof(double) * static_cast<std::size_t>(n)));
  out_ = static_cast<std::complex<double>*>(
      fftw_malloc(sizeof(fftw_complex) * static_cast<std::size_t>(n / 2 + 1)));
  if (in_ != nullptr && out_ != nullptr) {
    // FFTW_ESTIMATE: no timing runs at planning (which would also overwrite the buffers).
    plan_ = fftw_plan_dft_r2c_1d(n, in_, reinterpret_cast<fftw_complex*>(out_), FFTW_ESTIMATE);
  }
  if (plan_ == nullptr) {
    fftw_free(in_);
    fftw_free(out_);
    throw std::bad_alloc();
  }
}

RealFft::~RealFft() {
  const std::lock_guard<std::mutex> lock(planner_mutex());
  fftw_destroy_plan(static_cast<fftw_plan>(plan_));
  fftw_free(in_);
  fftw_free(out_);
}

void RealFft::execute() { fftw_execute(static_cast<fftw_plan>(plan_)); }

RealInverseFft::RealInverseFft(int n) : n_(n) {
  const std::lock_guard<std::mutex> lock(planner_mutex());
  in_ = static_cast<std::complex<double>*>(
      fftw_malloc(sizeof(fftw_complex) * static_cast<std::size_t>(n / 2 + 1)));
  out_ = static_cast<double*>(fftw_malloc(sizeof(double) * static_cast<std::size_t>(n)));
  if (in_ != nullptr && out_ != nullptr) {
    plan_ = fftw_plan_dft_c2r_1d(n, reinterpret_cast<fftw_complex*>(in_), out_, FFTW_ESTIMATE);
  }
  if (plan_ == nullptr) {
    fftw_free(in_);
    fftw_free(out_);
    throw std::bad_alloc();
  }
}

RealInverseFft::~RealInverseFft() {
  const std::lock_guard<std::mutex> lock(planner_mutex());
  fftw_destroy_plan(static_cast<fftw_plan>(plan_));
  fftw_free(in_);
  fftw_free(out_);
}

void RealInverseFft::execute() { fftw_execute(static_cast<fftw_plan>(plan_)); }

}  // namespace flexid::model
