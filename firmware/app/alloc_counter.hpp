// Counts heap allocations made by this process while counting is enabled, by replacing
// malloc/calloc/realloc/aligned allocation (which operator new and Eigen also use).
#pragma once

#include <cstddef>

namespace phomo::test {
void alloc_counting(bool on);
std::size_t alloc_count();
}  // namespace phomo::test
