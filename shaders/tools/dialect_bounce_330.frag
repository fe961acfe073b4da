#version 330 core
// GLSL 330: the first-bounce library (it includes lib/ao_volume.glsl), unchanged (tests/test_bounce.py).
#include "lib/ao_bounce.glsl"
#include "tools/dialect_bounce_probe.glsl"
