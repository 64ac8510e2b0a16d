// build-model: thin front end; the work is in the library.
#include "util/error.hpp"
int main() { return 0; }
