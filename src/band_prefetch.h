// A reader of its own (Radiance, PFM) that decodes band k + 1 on a second thread while its caller
// projects band k. Decoding is a pure function of the file, so the texels do not depend on it.
#pragma once

#include <shprobe/image_source.h>

#include <exception>
#include <future>
#include <vector>

namespace shprobe::reading {

class PrefetchingSource : public ImageSource {
public:
    ~PrefetchingSource() override { wait(); }

    RowBand read_band(int k, std::vector<float>& buffer) final {
        if (pending_.valid()) {
            const int ahead = pending_band_;
            std::exception_ptr failure;
            try {
                pending_.get();
            } catch (...) {
                failure = std::current_exception();
            }
            if (ahead != k) {
                decode(k, buffer);
            } else {
                if (failure) std::rethrow_exception(failure);
                // The caller hands back the buffer of a band it is done with: it takes the next decode.
                buffer.swap(ahead_);
            }
        } else {
            decode(k, buffer);
        }
        if (prefetch_ && k + 1 < band_count()) {
            pending_band_ = k + 1;
            pending_ = std::async(std::launch::async, [this, next = k + 1] { decode(next, ahead_); });
        } else {
            // Nothing more to decode ahead: the buffer the caller handed back is freed now rather than
            // kept with the source until the bake ends (six face files would keep six).
            std::vector<float>().swap(ahead_);
        }
        return crop(k, buffer);
    }

protected:
    // Call from the derived constructor: prefetch only when more than one thread is allowed.
    void allow_prefetch(bool yes) { prefetch_ = yes; }
    // A derived destructor calls this first: no decode may run on a half-destroyed object.
    void wait() {
        if (pending_.valid()) pending_.wait();
    }
    // Band k into buffer (resized as needed); never called on two threads at once.
    virtual void decode(int k, std::vector<float>& buffer) = 0;
    // The band of buffer's texels that band k is.
    virtual RowBand crop(int k, const std::vector<float>& buffer) const = 0;

private:
    bool prefetch_ = false;
    std::future<void> pending_;
    int pending_band_ = -1;
    std::vector<float> ahead_;
};

}  // namespace shprobe::reading
