// Compiled as part of microvol_stages' consumers: a header of a linked library is found.
#include "pipeline/io/image.h"
#include "pipeline/stages/median.h"
