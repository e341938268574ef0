#pragma once

// How far a long operation is: called from the operation's thread after each of its units of
// work (a slab of a mesh, a slice of a series) with the units done and the units in all, the
// last call with done == total. An empty callback is not called.

#include <functional>

namespace microvol {

using StepProgress = std::function<void(int done, int total)>;

}  // namespace microvol
