#version 300 es
// GLSL ES 3.00 (WebGL2): the first-bounce library with the precisions an ES engine states first.
precision highp float;
precision highp int;
precision highp sampler2D;
precision highp sampler3D;
#include "lib/ao_bounce.glsl"
#include "tools/dialect_bounce_probe.glsl"
