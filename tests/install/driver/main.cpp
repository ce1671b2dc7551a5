// Encodes the twist phomo-ctl would publish and decodes it back with the installed types;
// prints the fingerprint and the bytes (hex) for the test to compare with phomo's own.
#include <phomo/twist_t.hpp>

#include <cstdio>
#include <vector>

int main() {
  phomo::twist_t t{};
  t.utime = 123;
  t.frame_id = "camera";
  t.linear[0] = 0.25;
  t.angular[2] = -0.5;
  t.status = 0;
  t.instance = 42;
  std::vector<unsigned char> buf(t.getEncodedSize());
  if (t.encode(buf.data(), 0, static_cast<int>(buf.size())) != static_cast<int>(buf.size())) return 1;
  phomo::twist_t back{};
  if (back.decode(buf.data(), 0, static_cast<int>(buf.size())) != static_cast<int>(buf.size())) return 1;
  if (back.linear[0] != 0.25 || back.angular[2] != -0.5 || back.frame_id != "camera" || back.instance != 42) return 1;
  std::printf("fingerprint %016llx\n", static_cast<unsigned long long>(phomo::twist_t::getHash()));
  for (unsigned char c : buf) std::printf("%02x", c);
  std::printf("\n");
  return 0;
}
