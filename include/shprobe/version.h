#pragma once

#include <shprobe/version_config.h>

namespace shprobe {
inline constexpr const char* version = SHPROBE_VERSION_STRING;
}
