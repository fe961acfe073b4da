#version 330 core
// GLSL 330 core: the engine-facing library, included unchanged (see tests/test_dialects.py).
#include "lib/ao_volume.glsl"
#include "lib/ao_distance.glsl"
#include "tools/dialect_probe.glsl"
