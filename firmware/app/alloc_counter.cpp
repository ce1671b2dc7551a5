#include "alloc_counter.hpp"

#include <atomic>
#include <cstdlib>
#include <new>

extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void* __libc_memalign(std::size_t, std::size_t);
}

namespace {
std::atomic<bool> g_on{false};
std::atomic<std::size_t> g_count{0};
// per thread: a plain counter in static TLS (initial-exec: reading it never allocates)
thread_local std::size_t t_count __attribute__((tls_model("initial-exec"))) = 0;
inline void note() {
  if (g_on.load(std::memory_order_relaxed)) {
    g_count.fetch_add(1, std::memory_order_relaxed);
    ++t_count;
  }
}
}  // namespace

#ifndef PHOMO_NO_MALLOC_HOOK
extern "C" {
void* malloc(std::size_t n) {
  note();
  return __libc_malloc(n);
}
void* calloc(std::size_t a, std::size_t b) {
  note();
  return __libc_calloc(a, b);
}
void* realloc(void* p, std::size_t n) {
  note();
  return __libc_realloc(p, n);
}
void* memalign(std::size_t al, std::size_t n) {
  note();
  return __libc_memalign(al, n);
}
void* aligned_alloc(std::size_t al, std::size_t n) {
  note();
  return __libc_memalign(al, n);
}
int posix_memalign(void** out, std::size_t al, std::size_t n) {
  note();
  *out = __libc_memalign(al, n);
  return *out ? 0 : 12;
}
}
#endif

namespace phomo::test {
void alloc_counting(bool on) { g_on.store(on); }
std::size_t alloc_count() { return g_count.load(); }
std::size_t alloc_count_this_thread() { return t_count; }
}  // namespace phomo::test
