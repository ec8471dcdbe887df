// SPDX-License-Identifier: Apache-2.0
// Counter-based deterministic random numbers (SplitMix64 hashing of keys), so any sample of the
// simulation can be drawn independently of the order in which frames or cameras are produced.
#pragma once

#include <cmath>
#include <cstdint>
#include <initializer_list>

namespace mocap::sim {

// SplitMix64 finalizer (Steele, Lea, Flood, "Fast splittable pseudorandom number generators",
// OOPSLA 2014): a bijective 64-bit mixer with good avalanche.
inline uint64_t Mix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

// Hash of a sequence of keys (seed, stream, camera, frame, ...).
inline uint64_t HashKeys(std::initializer_list<uint64_t> keys) {
  uint64_t h = 0x6A09E667F3BCC909ull;
  for (uint64_t k : keys) h = Mix64(h ^ Mix64(k));
  return h;
}

// Uniform in [0, 1) from a hash (53 mantissa bits).
inline double UniformFromHash(uint64_t h) {
  return static_cast<double>(h >> 11) * (1.0 / 9007199254740992.0);
}

// Standard normal from a hash (Box–Muller on two derived uniforms).
inline double NormalFromHash(uint64_t h) {
  const double u1 = 1.0 - UniformFromHash(Mix64(h ^ 0x1234567ull));  // (0, 1]
  const double u2 = UniformFromHash(Mix64(h ^ 0x89ABCDEFull));
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
}

// A small sequential generator for bulk draws (noise tiles).
class SplitMix64 {
 public:
  explicit SplitMix64(uint64_t seed) : state_(seed) {}
  uint64_t Next() {
    state_ += 0x9E3779B97F4A7C15ull;
    uint64_t z = state_;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  double Uniform() { return UniformFromHash(Next()); }
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform(); }
  double Normal() { return NormalFromHash(Next()); }

 private:
  uint64_t state_;
};

}  // namespace mocap::sim
