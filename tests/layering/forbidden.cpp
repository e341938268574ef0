// Compiled with microvol_stages and microvol_io linked: the renderer's header must not be found,
// since neither links microvol_render (tests/tools/layering_check.sh expects this to fail).
#include "pipeline/render/renderer.h"
