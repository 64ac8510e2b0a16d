#pragma once
#include <cstdio>
#include <exception>

namespace wmscene::util {

inline int exit_code_for(const std::exception& e) {
  if (const auto* i = dynamic_cast<const Interrupted*>(&e)) return 128 + i->signal();
  return dynamic_cast<const InputError*>(&e) != nullptr ? 2 : 1;
}

template <class F>
int run_main(const char* program, F&& body) {
  try {
    return body();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: error: %s\n", program, e.what());
    return exit_code_for(e);
  }
}

}  // namespace wmscene::util
