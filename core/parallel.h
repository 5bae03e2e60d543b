// Runs body(i) for i in [0, n) on up to `threads` threads, each a contiguous chunk, with at
// least min_per_thread items per thread (fewer items run inline). body must be safe to call
// concurrently for different i. Deterministic: which thread runs i never changes a result
// written to slot i.
#pragma once

#include <algorithm>
#include <thread>
#include <vector>

namespace vipcap {

template <typename Body>
void ParallelFor(int n, int threads, int min_per_thread, const Body& body) {
  threads = std::max(1, std::min(threads, n / std::max(1, min_per_thread)));
  if (threads <= 1) {
    for (int i = 0; i < n; ++i) body(i);
    return;
  }
  std::vector<std::thread> pool;
  const int chunk = (n + threads - 1) / threads;
  for (int k = 0; k < threads; ++k) {
    pool.emplace_back([&, k] {
      for (int i = k * chunk; i < std::min(n, (k + 1) * chunk); ++i) body(i);
    });
  }
  for (std::thread& th : pool) th.join();
}

}  // namespace vipcap
