#include "parallel.h"

#include <algorithm>
#include <atomic>
#include <climits>
#include <cstdint>
#include <mutex>
#include <vector>

namespace shprobe::detail {

int resolve_threads(int requested) {
    if (requested > 0) return requested;
    return static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
}

Partition partition(int n, int threads, int grain) {
    constexpr long long chunks_per_thread = 8;
    Partition p;
    if (n <= 0) return p;
    if (grain > 0) {
        p.size = grain;
    } else {
        const long long dealt = chunks_per_thread * std::max(1, threads);
        p.size = static_cast<int>(std::max(1LL, (static_cast<long long>(n) + dealt - 1) / dealt));
    }
    p.chunks = n / p.size + (n % p.size != 0 ? 1 : 0);
    return p;
}

void run_chunks(int n, int threads, const Partition& p, const std::function<void(int begin, int end)>& chunk) {
    // The claim counter is 64-bit: every thread takes one number past the last chunk before it stops.
    std::atomic<std::int64_t> next{0};
    std::atomic<int> lowest_failed{INT_MAX};
    std::mutex failure_mutex;
    std::exception_ptr failure;
    auto work = [&] {
        for (;;) {
            const std::int64_t c = next.fetch_add(1, std::memory_order_relaxed);
            // Past a failed chunk nothing more is started; every chunk below it was claimed before it.
            if (c >= p.chunks || c > lowest_failed.load(std::memory_order_relaxed)) return;
            const int begin = static_cast<int>(c * p.size);
            const int end = static_cast<int>(std::min<std::int64_t>(n, (c + 1) * p.size));
            try {
                chunk(begin, end);
            } catch (...) {
                std::lock_guard lock(failure_mutex);
                if (c < lowest_failed.load(std::memory_order_relaxed)) {
                    lowest_failed.store(static_cast<int>(c), std::memory_order_relaxed);
                    failure = std::current_exception();
                }
            }
        }
    };
    const int count = std::min(threads, p.chunks);
    std::vector<std::thread> workers;
    workers.reserve(static_cast<std::size_t>(count - 1));
    try {
        for (int k = 1; k < count; ++k) workers.emplace_back(work);
    } catch (const std::system_error&) {  // fewer threads: the ones started and the caller share the chunks
    }
    work();
    for (std::thread& t : workers) t.join();
    if (failure) std::rethrow_exception(failure);
}

}  // namespace shprobe::detail
