// The parallel utilities (src/parallel.h, src/row_pool.h, src/band_projector.h): every item runs once,
// and an exception thrown on any thread — a worker's or the caller's — reaches the caller after every
// thread has finished, with the work not yet started skipped.
//
// Tests that need threads to meet (to prove that work really runs at once, or that a worker is inside
// its item when the caller throws) wait on each other with a deadline, so that a broken utility fails
// the test instead of hanging it.
#include "parallel.h"
#include "band_projector.h"
#include "row_pool.h"
#include "texel_sums.h"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <climits>
#include <condition_variable>
#include <mutex>
#include <set>
#include <stdexcept>
#include <string>
#include <thread>
#include <utility>
#include <vector>

namespace shprobe::detail {
namespace {

using namespace std::chrono_literals;

// Long enough for any thread of a loaded machine to get there; only a broken utility waits this long.
constexpr auto deadline = 20s;

// Spins (politely) until `done()` or the deadline; returns whether `done()` became true.
template <typename Done>
bool wait_until(Done&& done) {
    const auto end = std::chrono::steady_clock::now() + deadline;
    while (!done()) {
        if (std::chrono::steady_clock::now() > end) return false;
        std::this_thread::sleep_for(100us);
    }
    return true;
}

// The message of the exception `f` throws ("" if it throws none).
template <typename F>
std::string thrown_message(F&& f) {
    try {
        f();
    } catch (const std::exception& e) {
        return e.what();
    }
    return "";
}

// Threads that arrive wait until `count` of them have arrived (or the deadline passes).
class Meeting {
public:
    explicit Meeting(int count) : count_(count) {}
    bool arrive() {
        std::unique_lock lock(mutex_);
        ++arrived_;
        cv_.notify_all();
        return cv_.wait_for(lock, deadline, [&] { return arrived_ >= count_; });
    }

private:
    int count_, arrived_ = 0;
    std::mutex mutex_;
    std::condition_variable cv_;
};

// --- resolve_threads and the partition ---

TEST(ResolveThreads, ZeroIsEveryCoreAndACountIsKept) {
    EXPECT_EQ(resolve_threads(0), static_cast<int>(std::max(1u, std::thread::hardware_concurrency())));
    EXPECT_EQ(resolve_threads(1), 1);
    EXPECT_EQ(resolve_threads(7), 7);
}

TEST(ParallelFor, PartitionIsFixedContiguousChunks) {
    EXPECT_EQ(partition(0, 4, 0).chunks, 0);
    const Partition batch = partition(5, 2, 1);  // one map a chunk
    EXPECT_EQ(batch.size, 1);
    EXPECT_EQ(batch.chunks, 5);
    const Partition dirs = partition(4096, 2, 0);  // about 8 chunks a thread
    EXPECT_EQ(dirs.size, 256);
    EXPECT_EQ(dirs.chunks, 16);
    const Partition odd = partition(1001, 3, 0);  // ⌈1001/24⌉ = 42: 23 chunks, the last of 35
    EXPECT_EQ(odd.size, 42);
    EXPECT_EQ(odd.chunks, 24);
    const Partition few = partition(3, 8, 0);
    EXPECT_EQ(few.size, 1);
    EXPECT_EQ(few.chunks, 3);
    EXPECT_EQ(partition(10, 2, 4).chunks, 3);
}

// --- parallel_for ---

TEST(ParallelFor, EveryIndexRunsExactlyOnceByOneThreadPerChunkInOrder) {
    for (int n : {0, 1, 7, 1000, 4097})
        for (int threads : {1, 2, 3, 8})
            for (int grain : {0, 1, 5}) {
                SCOPED_TRACE("n " + std::to_string(n) + ", threads " + std::to_string(threads) + ", grain " +
                             std::to_string(grain));
                std::vector<std::atomic<int>> runs(static_cast<std::size_t>(n));
                std::vector<std::thread::id> who(static_cast<std::size_t>(n));
                std::vector<long long> when(static_cast<std::size_t>(n));
                std::atomic<long long> clock{0};
                parallel_for(
                    n, threads,
                    [&](int i) {
                        const std::size_t k = static_cast<std::size_t>(i);
                        ++runs[k];
                        who[k] = std::this_thread::get_id();
                        when[k] = clock++;
                    },
                    grain);
                for (int i = 0; i < n; ++i) ASSERT_EQ(runs[static_cast<std::size_t>(i)].load(), 1) << "index " << i;
                // Within a chunk: one thread, items in increasing order.
                const Partition p = partition(n, threads, grain);
                for (int i = 1; i < n; ++i)
                    if (i % p.size != 0) {
                        ASSERT_EQ(who[static_cast<std::size_t>(i)], who[static_cast<std::size_t>(i - 1)]) << "index " << i;
                        ASSERT_GT(when[static_cast<std::size_t>(i)], when[static_cast<std::size_t>(i - 1)]) << "index " << i;
                    }
            }
}

// `threads` threads in all, the caller among them: each item waits until every thread holds one.
TEST(ParallelFor, RunsOnThreadsThreadsTheCallerBeingOne) {
    for (int threads : {2, 4}) {
        Meeting meeting(threads);
        std::mutex mutex;
        std::set<std::thread::id> ids;
        std::atomic<int> missed{0};
        parallel_for(
            threads, threads,
            [&](int) {
                {
                    std::lock_guard lock(mutex);
                    ids.insert(std::this_thread::get_id());
                }
                if (!meeting.arrive()) ++missed;
            },
            1);
        EXPECT_EQ(missed.load(), 0) << threads << " threads never ran at once";
        EXPECT_EQ(ids.size(), static_cast<std::size_t>(threads));
        EXPECT_TRUE(ids.count(std::this_thread::get_id())) << "the caller ran no item";
    }
}

TEST(ParallelFor, OneThreadIsAPlainLoopOnTheCaller) {
    std::vector<int> order;
    const std::thread::id caller = std::this_thread::get_id();
    bool elsewhere = false;
    parallel_for(100, 1, [&](int i) {
        order.push_back(i);
        elsewhere = elsewhere || std::this_thread::get_id() != caller;
    });
    ASSERT_EQ(order.size(), 100u);
    for (int i = 0; i < 100; ++i) EXPECT_EQ(order[static_cast<std::size_t>(i)], i);
    EXPECT_FALSE(elsewhere);
    // An exception leaves the loop where a plain loop would.
    int ran = 0;
    EXPECT_EQ(thrown_message([&] {
                  parallel_for(100, 1, [&](int i) {
                      ++ran;
                      if (i == 10) throw std::runtime_error("item 10");
                  });
              }),
              "item 10");
    EXPECT_EQ(ran, 11);
}

// A worker throws while the caller is inside an item: the caller gets the worker's exception, and
// no chunk is started after it.
TEST(ParallelFor, AWorkersExceptionReachesTheCallerAndTheRestIsSkipped) {
    constexpr int n = 1000;
    const std::thread::id caller = std::this_thread::get_id();
    std::atomic<bool> worker_threw{false};
    std::atomic<int> started{0}, finished{0};
    bool caller_waited = true;
    const std::string message = thrown_message([&] {
        parallel_for(
            n, 2,
            [&](int) {
                ++started;
                if (std::this_thread::get_id() != caller) {
                    worker_threw = true;
                    ++finished;
                    throw std::runtime_error("worker failed");
                }
                // The caller's first item: held until the worker has thrown.
                if (!worker_threw && !wait_until([&] { return worker_threw.load(); })) caller_waited = false;
                std::this_thread::sleep_for(20ms);  // time for the worker to record its failure
                ++finished;
            },
            1);
    });
    EXPECT_EQ(message, "worker failed");
    EXPECT_TRUE(caller_waited) << "the worker never ran an item";
    EXPECT_EQ(started.load(), finished.load()) << "an item was still running when the exception reached the caller";
    EXPECT_LT(started.load(), 10) << "chunks kept being started after the failure";
}

// The caller throws while a worker is inside a slow item: the exception reaches the caller only once
// the worker has finished it, and nothing more is started.
TEST(ParallelFor, TheCallersExceptionWaitsForTheWorkersAndTheRestIsSkipped) {
    constexpr int n = 1000;
    const std::thread::id caller = std::this_thread::get_id();
    std::atomic<bool> worker_inside{false};
    std::atomic<int> started{0}, finished{0};
    bool worker_came = true;
    const std::string message = thrown_message([&] {
        parallel_for(
            n, 2,
            [&](int) {
                ++started;
                if (std::this_thread::get_id() == caller) {
                    if (!wait_until([&] { return worker_inside.load(); })) worker_came = false;
                    ++finished;
                    throw std::runtime_error("caller failed");
                }
                worker_inside = true;
                std::this_thread::sleep_for(200ms);
                ++finished;
            },
            1);
    });
    EXPECT_EQ(message, "caller failed");
    EXPECT_TRUE(worker_came) << "no worker ran an item";
    EXPECT_EQ(started.load(), finished.load()) << "the exception reached the caller before the worker finished";
    EXPECT_LT(started.load(), 10) << "chunks kept being started after the failure";
}

// Several items throw: the lowest one's exception is rethrown — the one a plain loop throws — even
// when a higher one throws first.
TEST(ParallelFor, TheLowestFailingItemsExceptionWins) {
    for (int threads : {1, 2, 4})
        for (int attempt = 0; attempt < 10; ++attempt) {
            const std::string message = thrown_message([&] {
                parallel_for(
                    64, threads,
                    [&](int i) {
                        if (i == 5) {
                            std::this_thread::sleep_for(5ms);
                            throw std::runtime_error("item 5");
                        }
                        if (i == 17 || i == 40) throw std::runtime_error("item " + std::to_string(i));
                    },
                    1);
            });
            ASSERT_EQ(message, "item 5") << threads << " threads";
        }
}

TEST(ParallelFor, NestsWithoutASharedPool) {
    std::vector<std::atomic<int>> runs(64);
    parallel_for(
        8, 4,
        [&](int i) {
            parallel_for(
                8, 3, [&](int j) { ++runs[static_cast<std::size_t>(i * 8 + j)]; }, 1);
        },
        1);
    for (const std::atomic<int>& r : runs) EXPECT_EQ(r.load(), 1);
}

// --- run_beside ---

TEST(RunBeside, RunsTheBackgroundOnAnotherThreadAtOnce) {
    std::atomic<bool> background_started{false};
    bool main_saw_it = false;
    std::thread::id background_id;
    run_beside([&] { main_saw_it = wait_until([&] { return background_started.load(); }); },
               [&] {
                   background_id = std::this_thread::get_id();
                   background_started = true;
               });
    EXPECT_TRUE(main_saw_it) << "main ran without the background running beside it";
    EXPECT_NE(background_id, std::this_thread::get_id());
}

TEST(RunBeside, MainsExceptionReachesTheCallerAfterTheBackgroundFinished) {
    std::atomic<bool> background_done{false};
    const std::string message = thrown_message([&] {
        run_beside([] { throw std::runtime_error("main failed"); },
                   [&] {
                       std::this_thread::sleep_for(100ms);
                       background_done = true;
                   });
    });
    EXPECT_EQ(message, "main failed");
    EXPECT_TRUE(background_done.load()) << "the exception reached the caller before the background finished";
}

TEST(RunBeside, MainsExceptionRequestsTheBackgroundsStop) {
    bool stopped = false;
    EXPECT_EQ(thrown_message([&] {
                  run_beside([] { throw std::runtime_error("main failed"); },
                             [&](std::stop_token stop) { stopped = wait_until([&] { return stop.stop_requested(); }); });
              }),
              "main failed");
    EXPECT_TRUE(stopped);
}

TEST(RunBeside, TheBackgroundsExceptionReachesTheCallerAfterMainFinished) {
    bool main_done = false;
    const std::string message = thrown_message([&] {
        run_beside(
            [&] {
                std::this_thread::sleep_for(50ms);
                main_done = true;
            },
            [] { throw std::runtime_error("background failed"); });
    });
    EXPECT_EQ(message, "background failed");
    EXPECT_TRUE(main_done);
}

TEST(RunBeside, WhenBothThrowMainsExceptionWins) {
    for (int attempt = 0; attempt < 5; ++attempt)
        EXPECT_EQ(thrown_message([] {
                      run_beside([] { throw std::runtime_error("main failed"); },
                                 [] { throw std::runtime_error("background failed"); });
                  }),
                  "main failed");
}

// --- RowPool ---

TEST(RowPool, EveryRowRunsOnceOnAThreadOfItsOwn) {
    for (int workers : {0, 1, 3}) {
        RowPool pool(workers);
        ASSERT_EQ(pool.thread_count(), workers + 1);
        for (int rows : {1, 5, 200}) {
            std::vector<std::atomic<int>> runs(static_cast<std::size_t>(rows));
            std::atomic<bool> bad_thread{false};
            pool.submit(rows, [&](int thread, int row) {
                if (thread < 0 || thread >= pool.thread_count()) bad_thread = true;
                ++runs[static_cast<std::size_t>(row)];
            });
            pool.wait();
            for (int i = 0; i < rows; ++i)
                EXPECT_EQ(runs[static_cast<std::size_t>(i)].load(), 1) << workers << " workers, row " << i;
            EXPECT_FALSE(bad_thread.load());
        }
    }
}

// A row's exception (the lowest failing row's) reaches the caller on wait(), the rows not yet claimed
// are skipped, and the pool then projects the next band as if nothing had happened.
TEST(RowPool, ARowsExceptionReachesWaitAndThePoolIsUsableAfterwards) {
    constexpr int rows = 4000;
    for (int workers : {0, 1, 3}) {
        SCOPED_TRACE(std::to_string(workers) + " workers");
        RowPool pool(workers);
        std::atomic<int> ran{0};
        pool.submit(rows, [&](int, int row) {
            ++ran;
            if (row == 37) {
                std::this_thread::sleep_for(10ms);  // so that row 3000 may well throw first
                throw std::runtime_error("row 37");
            }
            if (row == 3000) throw std::runtime_error("row 3000");
        });
        EXPECT_EQ(thrown_message([&] { pool.wait(); }), "row 37");
        EXPECT_LT(ran.load(), rows) << "rows kept being claimed after the failure";
        EXPECT_NO_THROW(pool.wait());  // the failure is reported once

        std::vector<std::atomic<int>> runs(100);
        pool.submit(100, [&](int, int row) { ++runs[static_cast<std::size_t>(row)]; });
        EXPECT_NO_THROW(pool.wait());
        for (const std::atomic<int>& r : runs) EXPECT_EQ(r.load(), 1);
    }
}

// Row 0 throws at once: every other row is above it, so no further run is claimed and the runs that
// other threads hold stop at their next row. A pool that went on would run some 3000 rows of 200 µs
// here; 250 rows is 50 ms for the failing thread to record its failure.
TEST(RowPool, RowsAboveAFailureAreSkipped) {
    constexpr int rows = 4000;
    for (int workers : {0, 1, 3}) {
        SCOPED_TRACE(std::to_string(workers) + " workers");
        RowPool pool(workers);
        std::atomic<int> ran{0};
        pool.submit(rows, [&](int, int row) {
            ++ran;
            if (row == 0) throw std::runtime_error("row 0");
            std::this_thread::sleep_for(200us);
        });
        EXPECT_EQ(thrown_message([&] { pool.wait(); }), "row 0");
        EXPECT_LT(ran.load(), 250);
    }
}

// Rows claimed by the caller (inside wait()) throw: the exception still surfaces from wait(), after
// the workers' rows in progress have finished.
TEST(RowPool, TheCallersRowExceptionWaitsForTheWorkers) {
    RowPool pool(1);
    const int caller = pool.thread_count() - 1;
    std::atomic<bool> worker_inside{false};
    std::atomic<int> started{0}, finished{0};
    pool.submit(1000, [&](int thread, int) {
        ++started;
        if (thread == caller) {
            wait_until([&] { return worker_inside.load(); });
            ++finished;
            throw std::runtime_error("caller's row");
        }
        if (!worker_inside.exchange(true)) std::this_thread::sleep_for(100ms);  // inside when the caller throws
        ++finished;
    });
    EXPECT_EQ(thrown_message([&] { pool.wait(); }), "caller's row");
    EXPECT_EQ(started.load(), finished.load()) << "wait() returned while a worker's row was running";
    EXPECT_LT(started.load(), 1000) << "rows kept being claimed after the failure";
}

// A pool destroyed with a band in flight (an exception unwinding the caller), failed or not, drains it
// first: no row runs after the destructor returns.
TEST(RowPool, IsDestroyedCleanlyWithABandInFlight) {
    for (bool failing : {false, true}) {
        std::atomic<int> started{0}, finished{0};
        {
            RowPool pool(2);
            pool.submit(500, [&](int, int row) {
                ++started;
                std::this_thread::sleep_for(100us);
                ++finished;
                if (failing && row == 3) throw std::runtime_error("row 3");
            });
        }
        const int after = started.load();
        EXPECT_EQ(after, finished.load());
        std::this_thread::sleep_for(20ms);
        EXPECT_EQ(started.load(), after) << "a row ran after the pool was destroyed";
    }
}

// --- BandProjector ---

// Row r's values are r + k/8 for value k; row `failing` throws, naming itself.
class TestKernel {
public:
    TestKernel(int order, int failing) : values_(3 * coefficient_count(order)), failing_(failing) {}
    TexelCensus project_row(const RowBand& band, int row, const NonFiniteOptions&, double* out) {
        if (row == failing_) throw std::runtime_error("row " + std::to_string(row));
        for (int k = 0; k < values_; ++k) out[k] = row + k / 8.0;
        TexelCensus c;
        c.texels = static_cast<std::uint64_t>(band.end_column - band.first_column);
        return c;
    }

private:
    int values_, failing_;
};

RowBand rows_of(int first, int rows, int width) {
    RowBand b;
    b.first_row = first;
    b.rows = rows;
    b.end_column = width;
    b.channels = 3;
    return b;
}

// The compensated sum of TestKernel's rows over `ranges` ([first, end) each), in row order.
SHCoefficients expected_sum(int order, std::initializer_list<std::pair<int, int>> ranges) {
    const int values = 3 * coefficient_count(order);
    std::vector<CompensatedSum> sums(static_cast<std::size_t>(values));
    for (const auto& [first, end] : ranges)
        for (int r = first; r < end; ++r)
            for (int k = 0; k < values; ++k) sums[static_cast<std::size_t>(k)].add(r + k / 8.0);
    SHCoefficients c(order);
    for (std::size_t i = 0; i < c.values.size(); ++i)
        for (std::size_t ch = 0; ch < 3; ++ch) c.values[i][ch] = sums[i * 3 + ch].value();
    return c;
}

TEST(BandProjector, AKernelsExceptionReachesTheCallerAndTheBandAddsNothing) {
    constexpr int width = 16, height = 200, order = 2, failing = 130;
    for (int workers : {0, 1, 3}) {
        SCOPED_TRACE(std::to_string(workers) + " workers");
        int kernels = 0;
        BandProjector<TestKernel> band(width, height, order, workers, {}, "test: band outside the map", [&] {
            ++kernels;
            return TestKernel(order, failing);
        });
        EXPECT_EQ(kernels, workers + 1);
        band.submit(rows_of(0, 50, width));
        band.submit(rows_of(50, 50, width));
        EXPECT_EQ(thrown_message([&] { band.wait(); }), "");
        band.submit(rows_of(100, 60, width));  // holds the failing row
        EXPECT_EQ(thrown_message([&] { band.wait(); }), "row 130");
        band.submit(rows_of(160, 40, width));
        const Projection p = band.result(CoefficientFrame::canonical);
        // Rows [0, 100) and [160, 200): none of the failed band's rows is added, not even those that ran.
        EXPECT_EQ(p.coefficients, expected_sum(order, {{0, 100}, {160, 200}}));
        EXPECT_EQ(p.census.texels, static_cast<std::uint64_t>(140 * width));
    }
}

// The failing band's exception also surfaces from the next submit(), which waits for it first.
TEST(BandProjector, AFailedBandSurfacesFromTheNextSubmit) {
    constexpr int width = 8, height = 64, order = 1;
    BandProjector<TestKernel> band(width, height, order, 1, {}, "test: band outside the map",
                                   [] { return TestKernel(order, 10); });
    band.submit(rows_of(0, 32, width));
    EXPECT_EQ(thrown_message([&] { band.submit(rows_of(32, 32, width)); }), "row 10");
    EXPECT_EQ(band.result(CoefficientFrame::canonical).coefficients, SHCoefficients(order));
}

TEST(BandProjector, RefusesABandOutsideTheMap) {
    constexpr int width = 8, height = 64, order = 1;
    BandProjector<TestKernel> band(width, height, order, 1, {}, "test: band outside the map",
                                   [] { return TestKernel(order, -1); });
    for (const RowBand& b : {rows_of(-1, 4, width), rows_of(60, 5, width), rows_of(0, 4, width + 1), rows_of(1, INT_MAX, width)})
        EXPECT_EQ(thrown_message([&] { band.submit(b); }), "test: band outside the map");
    RowBand grey_alpha = rows_of(0, 4, width);
    grey_alpha.channels = 2;
    EXPECT_EQ(thrown_message([&] { band.submit(grey_alpha); }), "test: band outside the map");
    band.submit(rows_of(0, 64, width));
    EXPECT_EQ(band.result(CoefficientFrame::canonical).coefficients, expected_sum(order, {{0, 64}}));
}

}  // namespace
}  // namespace shprobe::detail
