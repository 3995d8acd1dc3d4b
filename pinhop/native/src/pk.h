// pinhop's kernels: pure C functions over doubles (no allocation, no third-party headers),
// each the compiled twin of a Python function that stays the reference and the fallback.
// Built by pinhop/native/build.py into pinhop/native/_kernels; loaded by pinhop.native.
#pragma once

#include <cstdint>

#define PK_API extern "C" __attribute__((visibility("default")))

// Bump when a kernel's signature changes (pinhop.native checks it before using any).
#define PK_ABI_VERSION 1
