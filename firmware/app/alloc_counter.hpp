// Counts heap allocations made by this process while counting is enabled, by replacing
// malloc/calloc/realloc/aligned allocation (which operator new and Eigen also use).
#pragma once

#include <cstddef>

namespace phomo::test {
void alloc_counting(bool on);
std::size_t alloc_count();              // every thread's (LCM's receive thread included)
std::size_t alloc_count_this_thread();  // the calling thread's only: the per-frame path's figure
}  // namespace phomo::test
