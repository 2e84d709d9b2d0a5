// Internal: the one way the library runs independent work in parallel (after pbrt-v4's ParallelFor,
// src/pbrt/util/parallel.h), and the one place that turns a requested thread count into a real one.
// RowPool (row_pool.h) is the streaming case beside it: persistent workers fed one band at a time.
//
// Both functions here start their threads per call and join them all before they return, normally or
// by an exception, so no thread outlives the memory its work refers to, and a call may nest inside
// another (a batch runs several maps at once, each map its own parallel_for) without a shared pool to
// deadlock on. A thread that cannot be started (std::system_error) is done without: the caller does
// its share, and the results are the same.
#pragma once

#include <exception>
#include <functional>
#include <stop_token>
#include <system_error>
#include <thread>
#include <type_traits>

namespace shprobe::detail {

// The number of threads to use when `requested` were asked for: `requested` if it is 1 or more;
// otherwise (0, the documented spelling of "every core") the hardware's thread count, at least 1.
int resolve_threads(int requested);

// The fixed partition of parallel_for: items [c · size, min(n, (c + 1) · size)) form chunk c. `size` is
// `grain` if it is 1 or more; otherwise ⌈n / (8 · threads)⌉, about 8 chunks a thread: a thread whose
// chunks run slow (another process on its core) leaves the rest to the others, and however many cheap
// items there are (the rows of a picture, 4096 directions), a thread makes only some 8 claims.
struct Partition {
    int size = 1;
    int chunks = 0;
};
Partition partition(int n, int threads, int grain);

// The multi-threaded part of parallel_for (parallel.cpp): runs chunk(begin, end) for every chunk of
// `p` on min(threads, p.chunks) threads, the caller one of them, as parallel_for describes.
void run_chunks(int n, int threads, const Partition& p, const std::function<void(int begin, int end)>& chunk);

// Runs body(i) for every i in [0, n), on `threads` threads in all (a resolved count: see
// resolve_threads), the caller being one of them, and returns when every thread has finished. `body`
// is called from several threads at once; `grain` fixes the chunk size (1 for items of very unequal
// cost, such as the maps of a batch), 0 chooses it.
//
// The items are cut into the fixed partition above, and each chunk is run by one thread, its items in
// increasing order; threads claim chunks in increasing order as they become free (so maps of unequal
// cost — grain 1 — balance). When bodies write disjoint outputs, which thread ran an item therefore
// changes no value: results are bit-identical for any thread count and any grain.
//
// If a body throws, no chunk is claimed after that, the chunks already running finish (or throw), every
// thread is joined, and the exception of the lowest chunk that threw is rethrown on the caller. Chunks
// are claimed in order, so every chunk below a failing one has run: the exception rethrown is the one a
// plain loop over [0, n) would have thrown, whatever the thread count.
//
// With threads ≤ 1, or a single chunk, everything runs on the caller as that plain loop.
template <typename Body>
void parallel_for(int n, int threads, Body&& body, int grain = 0) {
    if (n <= 0) return;
    const Partition p = partition(n, threads, grain);
    if (threads <= 1 || p.chunks <= 1) {
        for (int i = 0; i < n; ++i) body(i);
        return;
    }
    run_chunks(n, threads, p, [&body](int begin, int end) {
        for (int i = begin; i < end; ++i) body(i);
    });
}

// Runs `background` on a new thread while the caller runs `main` (a file's hash beside its decoding,
// say), and returns when both have finished. If `background` takes a std::stop_token, a stop is
// requested on it as soon as `main` throws, so that it can give up early (its result is no longer
// wanted). `main` runs to its end whatever `background` does.
//
// Exceptions: main's is rethrown if it threw; otherwise background's, if it threw. Either way both have
// finished first, so neither outlives what it refers to.
template <typename Main, typename Background>
void run_beside(Main&& main, Background&& background) {
    std::stop_source stop;
    std::exception_ptr background_error;
    auto run_background = [&] {
        try {
            if constexpr (std::is_invocable_v<Background&, std::stop_token>)
                background(stop.get_token());
            else
                background();
        } catch (...) {
            background_error = std::current_exception();
        }
    };
    std::thread thread;
    try {
        thread = std::thread(run_background);
    } catch (const std::system_error&) {  // no thread to be had: run it on the caller after main
    }
    std::exception_ptr main_error;
    try {
        main();
    } catch (...) {
        main_error = std::current_exception();
        stop.request_stop();
    }
    if (thread.joinable())
        thread.join();
    else if (!main_error)
        run_background();
    if (main_error) std::rethrow_exception(main_error);
    if (background_error) std::rethrow_exception(background_error);
}

}  // namespace shprobe::detail
