// Finding and loading the OpenImageIO module (oiio_module.h) the first time it is needed.
//
// Looked for, in order:
//   1. $SHPROBE_OIIO_MODULE, when set (the module's path; for relocated installs and for tests);
//   2. beside the program and beside the object holding libshprobe: DIR/shprobe-oiio.so (the build
//      tree: build/shprobe, build/shprobe-oiio.so);
//   3. DIR/../shprobe-oiio.so (the test, benchmark and fuzz programs one level down in the build tree);
//   4. DIR/<bin-to-lib>/shprobe/shprobe-oiio.so, the install tree (bin/shprobe and
//      lib/shprobe/shprobe-oiio.so, the relative path computed by CMake from the install directories).
// The directories are the resolved ones (/proc/self/exe, dladdr), so a symlink to the program works.
#include "oiio_module.h"

#include <shprobe/error.h>

#include <dlfcn.h>

#include <climits>
#include <cstdlib>
#include <filesystem>
#include <mutex>
#include <vector>

#ifndef SHPROBE_MODULE_INSTALL_RELATIVE_DIR
#define SHPROBE_MODULE_INSTALL_RELATIVE_DIR "../lib/shprobe"
#endif

namespace shprobe::oiio_module {

namespace {

namespace fs = std::filesystem;

std::vector<fs::path> candidate_paths() {
    std::vector<fs::path> dirs;
    std::error_code ec;
    const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
    if (!ec) dirs.push_back(exe.parent_path());
    Dl_info self{};
    if (dladdr(reinterpret_cast<void*>(&candidate_paths), &self) != 0 && self.dli_fname != nullptr && self.dli_fname[0] != '\0') {
        const fs::path object = fs::canonical(self.dli_fname, ec);
        if (!ec && (dirs.empty() || object.parent_path() != dirs.front())) dirs.push_back(object.parent_path());
    }
    std::vector<fs::path> paths;
    if (const char* env = std::getenv("SHPROBE_OIIO_MODULE"); env != nullptr && env[0] != '\0') {
        paths.emplace_back(env);
        return paths;  // an explicit choice: nothing else is tried
    }
    for (const fs::path& d : dirs) paths.push_back(d / file_name);
    for (const fs::path& d : dirs) paths.push_back((d / ".." / file_name).lexically_normal());
    for (const fs::path& d : dirs) paths.push_back((d / SHPROBE_MODULE_INSTALL_RELATIVE_DIR / file_name).lexically_normal());
    return paths;
}

struct Loaded {
    const Api* api = nullptr;
    std::string failure;  // why it could not be loaded, when api is null
};

Loaded load() {
    Loaded result;
    std::string tried;
    for (const fs::path& p : candidate_paths()) {
        std::error_code ec;
        if (!fs::exists(p, ec)) {
            tried += (tried.empty() ? "" : ", ") + quote(p.string());
            continue;
        }
        // RTLD_LOCAL: the module's symbols (its own copy of the error and reading helpers) stay its own.
        void* handle = dlopen(p.c_str(), RTLD_NOW | RTLD_LOCAL);
        if (handle == nullptr) {
            const char* why = dlerror();
            result.failure = quote(p.string()) + " cannot be loaded: " + (why ? why : "unknown error");
            return result;
        }
        const auto entry = reinterpret_cast<EntryPoint>(dlsym(handle, entry_point));
        const Api* a = entry ? entry() : nullptr;
        if (a == nullptr || a->abi_version != abi_version || a->image_info_size != sizeof(ImageInfo) ||
            a->read_options_size != sizeof(ReadOptions) || a->row_band_size != sizeof(RowBand)) {
            result.failure = quote(p.string()) + " is not the module of this shprobe (another build or version)";
            return result;  // the handle stays open: the module may not be unloadable, and it costs nothing now
        }
        a->set_console_mutex(&console_mutex());
        result.api = a;
        return result;
    }
    result.failure = "it is not installed (looked for " + tried + ")";
    return result;
}

}  // namespace

}  // namespace shprobe::oiio_module

namespace shprobe {

std::mutex& console_mutex() {
    static std::mutex mutex;
    return mutex;
}

}  // namespace shprobe

namespace shprobe::oiio_module {

const Api& api(const std::string& what_for) {
    static std::once_flag once;
    static Loaded loaded;
    std::call_once(once, [] { loaded = load(); });
    if (loaded.api == nullptr)
        throw Error(ExitCode::internal, what_for + ": needs shprobe's OpenImageIO module " + std::string(file_name) + ", but " + loaded.failure);
    return *loaded.api;
}

}  // namespace shprobe::oiio_module
