#version 300 es
// GLSL ES 3.00 (WebGL2): fragment shaders have no default float precision, and sampler3D
// has none in any stage, so the engine states both before including the library.
precision highp float;
precision highp int;
precision highp sampler2D;
precision highp sampler3D;
#include "lib/ao_volume.glsl"
#include "lib/ao_distance.glsl"
#include "tools/dialect_probe.glsl"
