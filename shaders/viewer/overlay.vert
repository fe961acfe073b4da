#version 410 core
// aogpu viewer: a screen-space rectangle showing a texture (the text panel).

in vec2 in_corner;              // [0, 1]^2, y down

uniform vec4 u_rect;            // x, y, width, height in pixels from the top left
uniform vec2 u_viewport;        // viewport width, height in pixels

out vec2 v_uv;

void main()
{
    v_uv = in_corner;
    vec2 pixel = u_rect.xy + in_corner * u_rect.zw;
    vec2 ndc = vec2(pixel.x / u_viewport.x * 2.0 - 1.0, 1.0 - pixel.y / u_viewport.y * 2.0);
    gl_Position = vec4(ndc, 0.0, 1.0);
}
