// Internal: the pool every streaming projector shares — a fixed set of workers that runs the rows of
// one band at a time (the streaming case beside parallel.h's parallel_for). Who computes a row, and
// when, never changes what is summed: results are bit-identical for any worker count.
#pragma once

#include <shprobe/error.h>
#include <shprobe/projection.h>

#include <algorithm>
#include <atomic>
#include <climits>
#include <cmath>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <exception>
#include <functional>
#include <mutex>
#include <system_error>
#include <thread>
#include <utility>
#include <vector>

namespace shprobe::detail {

// Runs `row(thread, i)` for i = 0 … rows−1 of a band on `workers` threads and on the caller; the rows
// write their results where the caller's function puts them (BandProjector: one slot per row, summed
// in row order), so a row's result never depends on who computed it. At most one band is in flight.
// The caller is never idle while a band it waits for has rows not yet claimed: wait() takes rows from
// the same counter as the workers (with 0 workers, submit() runs them all), so T threads in all means
// T − 1 workers. Rows are claimed in runs from an atomic counter (guided: see run_rows). A worker joins
// a band only while it is accepting; wait() closes it once every row is done and no worker is inside
// it, and the destructor drains a band still in flight (an exception unwinding the caller), so no
// worker ever touches memory the caller has released.
//
// If a row throws, no run is claimed after that, and the runs already claimed stop short of it (rows
// below it still run: one of them may throw too); wait() rethrows the exception of the lowest row that
// threw. Runs are claimed in row order, so every row below a failing one has run: that is the
// exception a plain loop over the band would have thrown, whatever the worker count. The pool is then
// ready for the next band.
class RowPool {
public:
    using RowFunction = std::function<void(int thread, int row)>;

    // `workers` background threads (fewer if the system refuses to start more: thread_count() says).
    explicit RowPool(int workers) {
        threads_.reserve(static_cast<std::size_t>(std::max(0, workers)));
        try {
            for (int i = 0; i < workers; ++i) threads_.emplace_back([this, i] { worker_loop(i); });
        } catch (const std::system_error&) {  // the rows are shared by the workers started and the caller
        }
    }
    ~RowPool() {
        {
            std::unique_lock lock(mutex_);
            accepting_ = false;
            work_done_.wait(lock, [&] { return busy_ == 0; });
            stopping_ = true;
        }
        work_ready_.notify_all();
        for (std::thread& t : threads_) t.join();
    }
    RowPool(const RowPool&) = delete;
    RowPool& operator=(const RowPool&) = delete;

    // The threads that run rows, each with an index for per-thread state (a kernel): workers
    // 0 … thread_count()−2, then the caller (index thread_count()−1).
    int thread_count() const { return static_cast<int>(threads_.size()) + 1; }

    void submit(int rows, RowFunction row) {
        if (in_flight_) throw Error(ExitCode::internal, "RowPool: a band is already in flight");
        row_ = std::move(row);
        rows_ = rows;
        next_ = 0;
        lowest_failed_.store(INT_MAX, std::memory_order_relaxed);
        rows_done_ = 0;
        in_flight_ = true;
        if (threads_.empty()) {
            rows_done_ = run_rows(caller_index());
            return;
        }
        {
            std::lock_guard lock(mutex_);
            accepting_ = true;
            ++generation_;
        }
        work_ready_.notify_all();
    }

    // Waits until every row of the band in flight (if any) has run; rethrows a row's exception.
    void wait() {
        if (!in_flight_) return;
        if (!threads_.empty()) {
            const int done = run_rows(caller_index());  // the rows no worker has claimed yet
            std::unique_lock lock(mutex_);
            rows_done_ += done;
            work_done_.wait(lock, [&] { return busy_ == 0 && (rows_done_ >= rows_ || failure_); });
            accepting_ = false;
        }
        in_flight_ = false;
        if (failure_) std::rethrow_exception(std::exchange(failure_, nullptr));
    }

private:
    int caller_index() const { return static_cast<int>(threads_.size()); }

    int run_rows(int thread) {
        int done = 0, row = 0;
        try {
            for (;;) {
                // Guided claims: a run of consecutive rows, a share of what is left that shrinks to
                // one row as the band empties. Each thread reads the map in long runs (rows dealt
                // out one by one would alternate between the threads, which is markedly slower), and
                // the band still ends nearly balanced: the last runs are single rows.
                int first = next_.load(std::memory_order_relaxed), count = 0;
                do {
                    if (first >= rows_) return done;
                    count = std::max(1, (rows_ - first) / (2 * thread_count()));
                } while (!next_.compare_exchange_weak(first, first + count));
                // Rows above a failed one are not needed: the exception to report is the lowest row's.
                for (row = first; row < first + count && row < lowest_failed_.load(std::memory_order_relaxed); ++row) {
                    row_(thread, row);
                    ++done;
                }
            }
        } catch (...) {
            next_.store(rows_);  // no run is claimed after a failure
            std::lock_guard lock(mutex_);
            if (!failure_ || row < lowest_failed_.load(std::memory_order_relaxed)) {
                failure_ = std::current_exception();
                lowest_failed_.store(row, std::memory_order_relaxed);
            }
        }
        return done;
    }

    void worker_loop(int thread) {
        std::uint64_t seen = 0;
        for (;;) {
            {
                std::unique_lock lock(mutex_);
                work_ready_.wait(lock, [&] { return stopping_ || generation_ != seen; });
                if (stopping_) return;
                seen = generation_;
                if (!accepting_) continue;
                ++busy_;
            }
            const int done = run_rows(thread);
            {
                std::lock_guard lock(mutex_);
                --busy_;
                rows_done_ += done;
            }
            work_done_.notify_all();
        }
    }

    RowFunction row_;
    int rows_ = 0;
    bool in_flight_ = false;
    // The lowest row that threw (INT_MAX: none): written under mutex_, read by every row's loop.
    std::atomic<int> lowest_failed_{INT_MAX};
    // The row counter has a cache line of its own: every claim writes it, and the fields that every
    // row reads (row_, rows_, lowest_failed_) would otherwise be invalidated in the other cores' caches.
    alignas(64) std::atomic<int> next_{0};
    alignas(64) int rows_done_ = 0;
    std::exception_ptr failure_;
    std::vector<std::thread> threads_;
    std::mutex mutex_;
    std::condition_variable work_ready_, work_done_;
    std::uint64_t generation_ = 0;
    bool accepting_ = false;
    int busy_ = 0;
    bool stopping_ = false;
};

}  // namespace shprobe::detail
