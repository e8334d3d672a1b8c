#pragma once
// Portable, explicit random numbers for the generator. The standard library's
// distributions differ between implementations, so everything here is spelled out:
// the same seed gives the same sequence on every platform and thread count.
#include <cmath>
#include <cstdint>

namespace voom::synth {

// 64-bit finaliser (xor-shift-multiply avalanche): every input bit affects every output bit.
inline uint64_t Mix64(uint64_t x) {
  x ^= x >> 30;
  x *= 0xbf58476d1ce4e5b9ULL;
  x ^= x >> 27;
  x *= 0x94d049bb133111ebULL;
  x ^= x >> 31;
  return x;
}

inline uint64_t HashCombine(uint64_t a, uint64_t b) {
  return Mix64(a * 0x9e3779b97f4a7c15ULL + Mix64(b + 0x632be59bd9b4e019ULL));
}

inline uint64_t HashCombine(uint64_t a, uint64_t b, uint64_t c) { return HashCombine(HashCombine(a, b), c); }

// Uniform [0, 1) from the top 53 bits.
inline double ToUnit(uint64_t bits) { return double(bits >> 11) * (1.0 / 9007199254740992.0); }

// Counter-based generator: state advances by a constant, output is the mixed state.
class Rng {
 public:
  explicit Rng(uint64_t seed) : state_(Mix64(seed ^ 0x5851f42d4c957f2dULL)) {}
  uint64_t Next() {
    state_ += 0x9e3779b97f4a7c15ULL;
    return Mix64(state_);
  }
  double Uniform() { return ToUnit(Next()); }
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform(); }
  // Integer in [0, n).
  int UniformInt(int n) { return n <= 0 ? 0 : int(Uniform() * n) % n; }
  bool Bernoulli(double p) { return Uniform() < p; }
  // Standard normal by Box-Muller (one value per call; the second is discarded so the
  // number of draws per call is fixed).
  double Normal() {
    const double u1 = 1.0 - Uniform();  // (0, 1]
    const double u2 = Uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
  }
  // Poisson by multiplication of uniforms (fine for small means).
  int Poisson(double mean) {
    if (mean <= 0) return 0;
    const double limit = std::exp(-mean);
    int k = 0;
    double product = Uniform();
    while (product > limit && k < 1000) {
      ++k;
      product *= Uniform();
    }
    return k;
  }

 private:
  uint64_t state_;
};

}  // namespace voom::synth
