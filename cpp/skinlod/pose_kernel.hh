// Kernels whose loops run over the example poses are also compiled for AVX2, picked at load time
// where the CPU has it. Without FMA contraction (AVX2 alone does not enable FMA), so both versions
// round identically and the results do not depend on the machine.
#pragma once

#if defined(__GNUC__) && defined(__x86_64__) && defined(__linux__)
#define SKINLOD_POSE_KERNEL __attribute__((target_clones("avx2", "default")))
#else
#define SKINLOD_POSE_KERNEL
#endif
