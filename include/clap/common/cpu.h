// What the machine this runs on can do, where the project's choices depend on it.
#pragma once

#include <cstdint>
#include <optional>

namespace clap {

// Whether the CPU does bfloat16 arithmetic natively (x86-64: AVX-512 BF16 or
// AMX-BF16, by cpuid). Without it oneDNN emulates bf16, and autocast to it
// is many times slower than float32 instead of faster (docs/results.md,
// "Speed"). Empty where the architecture gives no answer (not x86-64).
std::optional<bool> cpu_has_native_bf16();

// The memory the kernel says a new allocation can have without swapping
// (Linux: /proc/meminfo's MemAvailable), bytes. Empty where it cannot tell.
std::optional<std::uint64_t> available_memory_bytes();

}  // namespace clap
