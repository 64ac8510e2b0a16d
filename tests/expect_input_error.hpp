// A call that must be refused with util::InputError whose message names `part` (the option or
// the field): a failure when it returns, throws something else, or names something else.
#pragma once
#include <gtest/gtest.h>

#include <string>

#include "util/error.hpp"

namespace wmscene::test_support {

template <class F>
void expect_input_error(F&& call, const std::string& part, const std::string& what_call) {
  try {
    call();
    ADD_FAILURE() << what_call << ": accepted";
  } catch (const util::InputError& e) {
    EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << what_call << ": " << e.what();
  }
}

}  // namespace wmscene::test_support
